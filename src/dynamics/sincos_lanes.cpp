// The two-lane constants of sincos_rad, in a file of their own (sincos_detail.hpp says why).
#include "sincos_detail.hpp"

namespace vsfc::detail {

namespace {

constexpr lanes::V2 both(double v) {
  return lanes::V2{v, v};
}

constexpr SincosConstants<lanes::V2> make_lanes() {
  SincosConstants<lanes::V2> k{};
  k.two_over_pi = both(kTwoOverPi), k.magic = both(kRoundMagic);
  k.pio2_1 = both(kPio2_1), k.pio2_2 = both(kPio2_2), k.pio2_3 = both(kPio2_3);
  k.one = both(1.0), k.half = both(0.5);
  for (int j = 0; j < 8; ++j) k.s[j] = both(kS[j]), k.c[j] = both(kC[j]);
  return k;
}

}  // namespace

const SincosConstants<lanes::V2> kLanes = make_lanes();

}  // namespace vsfc::detail
