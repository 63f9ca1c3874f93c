#pragma once
// The force sensor's sampling chain, applied to the compensated sensor signal at each sample, in
// this order: bias, noise, quantisation, range (saturation), delay. Sensor frame S, N.
#include <Eigen/Core>
#include <cstdint>
#include <random>
#include <vector>

namespace vsfc {

struct SensorChainParams {
  Eigen::Vector3d bias_S_N = Eigen::Vector3d::Zero();  ///< added to every sample, sensor frame
  double noise_std_N = 0.0;                            ///< white Gaussian noise per axis (0: none)
  uint64_t noise_seed = 1;                             ///< seed of the noise generator (mt19937_64)
  double quantisation_N = 0.0;                         ///< resolution (0: none)
  double range_N = 200.0;                              ///< per-axis saturation
  int delay_samples = 0;  ///< a sample is delivered this many samples late
};

class SensorChain {
 public:
  /// Allocates the delay ring once; sample() never allocates.
  explicit SensorChain(const SensorChainParams& p);
  /// The sample delivered now for the signal force_S (N, sensor frame); `saturated` tells
  /// whether the range clipped this sample (before the delay).
  Eigen::Vector3d sample(const Eigen::Vector3d& force_S, bool& saturated);

 private:
  SensorChainParams p_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
  long count_ = 0;
  std::vector<Eigen::Vector3d> buffer_;
};

}  // namespace vsfc
