#pragma once
// Bias calibration of the force sensor before ENABLE (docs/runner.md, "Sequence" 5): the wrench
// is averaged while the arm is still and out of contact; a noisy or moving arm is refused.
#include <algorithm>
#include <string>

#include "vsfc/control/controller.hpp"
#include "vsfc/model/robot_model.hpp"

namespace vsfc {

class BiasCalibration {
 public:
  /// One new force sample f_S (sensor frame, the predicted tool load removed, N), taken at joint
  /// rates qd (rad/s).
  void add(const Vec3& f_S, const VecN& qd) {
    sum_ += f_S, sum2_ += f_S.cwiseProduct(f_S), ++samples_;
    max_rate_ = std::max(max_rate_, qd.cwiseAbs().maxCoeff());
  }
  long samples() const { return samples_; }

  struct Result {
    bool ok = false;
    Vec3 bias = Vec3::Zero();   ///< mean of the samples, sensor frame, N
    Vec3 sd = Vec3::Zero();     ///< their standard deviation per axis, N
    double max_rate_rad_s = 0;  ///< the largest joint rate seen
    std::string refusal;        ///< !ok: why, with the values and the limits
  };
  /// Refuses fewer than 2 samples, a standard deviation above noise_max_N on an axis (N) or a
  /// joint rate above still_rad_s (rad/s).
  Result finish(double noise_max_N, double still_rad_s) const;

 private:
  Vec3 sum_ = Vec3::Zero(), sum2_ = Vec3::Zero();
  double max_rate_ = 0;
  long samples_ = 0;
};

}  // namespace vsfc
