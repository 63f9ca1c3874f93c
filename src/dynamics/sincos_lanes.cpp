// The two-lane constants of sincos_rad, in a file of their own (sincos_detail.hpp says why).
#include "sincos_detail.hpp"

namespace vsfc::detail {

const Lanes kLanes = {{kTwoOverPi, kTwoOverPi},
                      {kRoundMagic, kRoundMagic},
                      {kPio2_1, kPio2_1},
                      {kPio2_2, kPio2_2},
                      {kPio2_3, kPio2_3},
                      {1.0, 1.0},
                      {0.5, 0.5},
                      {{kS[0], kS[0]},
                       {kS[1], kS[1]},
                       {kS[2], kS[2]},
                       {kS[3], kS[3]},
                       {kS[4], kS[4]},
                       {kS[5], kS[5]},
                       {kS[6], kS[6]},
                       {kS[7], kS[7]}},
                      {{kC[0], kC[0]},
                       {kC[1], kC[1]},
                       {kC[2], kC[2]},
                       {kC[3], kC[3]},
                       {kC[4], kC[4]},
                       {kC[5], kC[5]},
                       {kC[6], kC[6]},
                       {kC[7], kC[7]}}};

}  // namespace vsfc::detail
