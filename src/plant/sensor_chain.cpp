#include "vsfc/plant/sensor_chain.hpp"

#include <algorithm>
#include <cmath>

namespace vsfc {

SensorChain::SensorChain(const SensorChainParams& p)
    : p_(p), rng_(p.noise_seed), buffer_(static_cast<size_t>(p.delay_samples) + 1) {}

Eigen::Vector3d SensorChain::sample(const Eigen::Vector3d& force_S, bool& saturated) {
  Eigen::Vector3d f = force_S + p_.bias_S_N;
  if (p_.noise_std_N > 0)
    for (int i = 0; i < 3; ++i) f[i] += p_.noise_std_N * normal_(rng_);
  if (p_.quantisation_N > 0)
    for (int i = 0; i < 3; ++i) f[i] = p_.quantisation_N * std::round(f[i] / p_.quantisation_N);
  saturated = false;
  for (int i = 0; i < 3; ++i)
    if (std::abs(f[i]) > p_.range_N) {
      f[i] = std::copysign(p_.range_N, f[i]);
      saturated = true;
    }
  // A ring of delay + 1 samples: the sample from `delay` samples ago (the first one until then).
  const long d = p_.delay_samples;
  if (count_ == 0) std::fill(buffer_.begin(), buffer_.end(), f);
  buffer_[static_cast<size_t>(count_ % (d + 1))] = f;
  ++count_;
  return buffer_[static_cast<size_t>((count_ > d ? count_ - 1 - d : 0) % (d + 1))];
}

}  // namespace vsfc
