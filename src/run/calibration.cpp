// Bias calibration (include/vsfc/run/calibration.hpp).
#include "vsfc/run/calibration.hpp"

#include <fmt/format.h>

namespace vsfc {

BiasCalibration::Result BiasCalibration::finish(double noise_max_N, double still_rad_s) const {
  Result r;
  r.max_rate_rad_s = max_rate_;
  if (samples_ < 2) {
    r.refusal = "bias calibration: fewer than 2 force samples while monitoring";
    return r;
  }
  const double n = static_cast<double>(samples_);
  r.bias = sum_ / n;
  r.sd = (sum2_ / n - r.bias.cwiseProduct(r.bias)).cwiseMax(0).cwiseSqrt();
  r.ok = r.sd.maxCoeff() <= noise_max_N && max_rate_ <= still_rad_s;
  if (!r.ok)
    r.refusal = fmt::format(
        "bias calibration refused: force standard deviation [{:.4g}, {:.4g}, {:.4g}] N (at most "
        "run.calibrate_noise_max_N = {} N), largest joint rate {:.3g} rad/s (at most "
        "run.calibrate_still_rad_s = {} rad/s): the arm must be still and out of contact",
        r.sd[0], r.sd[1], r.sd[2], noise_max_N, max_rate_, still_rad_s, still_rad_s);
  return r;
}

}  // namespace vsfc
