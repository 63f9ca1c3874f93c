// The force sensor's sampling chain on its own, from typed parameters (plant/sensor_chain.hpp).
#include "vsfc/plant/sensor_chain.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "common/alloc_counter.hpp"

namespace vsfc {
namespace {

using V3 = Eigen::Vector3d;

TEST(SensorChain, DelayDeliversTheSampleFromDelaySamplesAgoAndTheFirstUntilThen) {
  SensorChainParams p;
  p.delay_samples = 2;
  SensorChain chain(p);
  bool sat = true;
  std::vector<double> out;
  for (int k = 0; k < 6; ++k) out.push_back(chain.sample(V3(k + 1.0, 0, 0), sat).x());
  EXPECT_FALSE(sat);
  // Inputs 1..6: the first sample twice more, then each input two samples late.
  const std::vector<double> expected = {1, 1, 1, 2, 3, 4};
  EXPECT_EQ(out, expected);
}

TEST(SensorChain, BiasThenQuantisationThenRangeInThatOrder) {
  SensorChainParams p;
  p.bias_S_N = V3(0.26, 0, -0.26);
  p.quantisation_N = 0.5;
  p.range_N = 10.0;
  SensorChain chain(p);
  bool sat = false;
  // 1.0 + 0.26 = 1.26 -> 1.5 (quantised after the bias; before it, 1.0 + 0.26 would stay 1.26).
  V3 f = chain.sample(V3(1.0, 0.74, 0.0), sat);
  EXPECT_DOUBLE_EQ(f.x(), 1.5);
  EXPECT_DOUBLE_EQ(f.y(), 0.5);
  EXPECT_DOUBLE_EQ(f.z(), -0.5);
  EXPECT_FALSE(sat);
  // 12 N on y is clipped to the range and flagged; x stays.
  f = chain.sample(V3(1.0, 12.0, -3.0), sat);
  EXPECT_DOUBLE_EQ(f.y(), 10.0);
  EXPECT_DOUBLE_EQ(f.x(), 1.5);
  EXPECT_TRUE(sat);
  f = chain.sample(V3(1.0, -12.0, -3.0), sat);
  EXPECT_DOUBLE_EQ(f.y(), -10.0);
  EXPECT_TRUE(sat);
}

TEST(SensorChain, NoiseIsSeededAndHasItsStandardDeviation) {
  SensorChainParams p;
  p.noise_std_N = 0.3;
  p.noise_seed = 42;
  SensorChain a(p), b(p);
  p.noise_seed = 43;
  SensorChain c(p);
  bool sat = false;
  const long N = 20000;
  double sum = 0, sum2 = 0;
  bool all_same = true, any_other = false;
  for (long k = 0; k < N; ++k) {
    const V3 fa = a.sample(V3::Zero(), sat), fb = b.sample(V3::Zero(), sat);
    const V3 fc = c.sample(V3::Zero(), sat);
    all_same = all_same && fa == fb;
    any_other = any_other || fa != fc;
    sum += fa.x();
    sum2 += fa.x() * fa.x();
  }
  EXPECT_TRUE(all_same);   // the same seed gives the same samples
  EXPECT_TRUE(any_other);  // another seed gives others
  const double mean = sum / N, sd = std::sqrt(sum2 / N - mean * mean);
  // The sample standard deviation of N normal draws has a relative error of about 1/sqrt(2N)
  // (0.5 %); 3 % is six of those. The mean's error is sd/sqrt(N) (0.002 N); 0.01 N is five.
  EXPECT_NEAR(sd, 0.3, 0.03 * 0.3);
  EXPECT_NEAR(mean, 0.0, 0.01);
}

TEST(SensorChain, SampleDoesNotAllocate) {
  SensorChainParams p;
  p.delay_samples = 5;
  p.noise_std_N = 0.1;
  SensorChain chain(p);
  bool sat = false;
  long before = 0, after = 0;
  {
    test::AllocationGuard guard;
    before = test::allocations_counted();
    for (int k = 0; k < 100; ++k) chain.sample(V3(1, 2, 3), sat);
    after = test::allocations_counted();
  }
  EXPECT_EQ(after, before);
}

}  // namespace
}  // namespace vsfc
