// Bias calibration: the mean of a still, quiet arm's samples; a noisy or moving arm is refused
// with the values and the limits (docs/runner.md, "Sequence" 5).
#include "vsfc/run/calibration.hpp"

#include <gtest/gtest.h>

namespace vsfc {
namespace {

constexpr double kNoiseMax_N = 0.2, kStill_rad_s = 1e-3;

VecN rates(double r) {
  VecN qd = VecN::Zero(6);
  qd[2] = r;
  return qd;
}

TEST(BiasCalibration, AveragesTheBiasOfAStillQuietArm) {
  BiasCalibration cal;
  for (int i = 0; i < 100; ++i)  // +-0.1 N about (1, -2, 3) N: standard deviation 0.1 N
    cal.add(Vec3(1, -2, 3) + Vec3::Constant(i % 2 ? 0.1 : -0.1), rates(i % 2 ? 5e-4 : -9e-4));
  const BiasCalibration::Result r = cal.finish(kNoiseMax_N, kStill_rad_s);
  ASSERT_TRUE(r.ok) << r.refusal;
  EXPECT_TRUE(r.refusal.empty());
  EXPECT_EQ(cal.samples(), 100);
  EXPECT_NEAR(r.bias.x(), 1, 1e-12);
  EXPECT_NEAR(r.bias.y(), -2, 1e-12);
  EXPECT_NEAR(r.bias.z(), 3, 1e-12);
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(r.sd[a], 0.1, 1e-9);
  EXPECT_EQ(r.max_rate_rad_s, 9e-4);
}

TEST(BiasCalibration, RefusesANoisyArm) {
  BiasCalibration cal;
  for (int i = 0; i < 100; ++i) cal.add(Vec3(0, 0, i % 2 ? 0.25 : -0.25), rates(0));
  const BiasCalibration::Result r = cal.finish(kNoiseMax_N, kStill_rad_s);
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.refusal,
            "bias calibration refused: force standard deviation [0, 0, 0.25] N (at most "
            "run.calibrate_noise_max_N = 0.2 N), largest joint rate 0 rad/s (at most "
            "run.calibrate_still_rad_s = 0.001 rad/s): the arm must be still and out of contact");
  // The same spread just inside the limit is accepted.
  BiasCalibration quiet;
  for (int i = 0; i < 100; ++i) quiet.add(Vec3(0, 0, i % 2 ? 0.19 : -0.19), rates(0));
  EXPECT_TRUE(quiet.finish(kNoiseMax_N, kStill_rad_s).ok);
}

TEST(BiasCalibration, RefusesAMovingArm) {
  BiasCalibration cal;
  for (int i = 0; i < 100; ++i) cal.add(Vec3(0.5, 0.5, 0.5), rates(i == 50 ? -1.1e-3 : 0));
  const BiasCalibration::Result r = cal.finish(kNoiseMax_N, kStill_rad_s);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.refusal.find("largest joint rate 0.0011 rad/s (at most "
                           "run.calibrate_still_rad_s = 0.001 rad/s)"),
            std::string::npos)
      << r.refusal;
  BiasCalibration still;
  for (int i = 0; i < 100; ++i) still.add(Vec3(0.5, 0.5, 0.5), rates(i == 50 ? -0.9e-3 : 0));
  EXPECT_TRUE(still.finish(kNoiseMax_N, kStill_rad_s).ok);
}

TEST(BiasCalibration, RefusesFewerThanTwoSamples) {
  BiasCalibration cal;
  cal.add(Vec3(1, 1, 1), rates(0));
  const BiasCalibration::Result r = cal.finish(kNoiseMax_N, kStill_rad_s);
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.refusal, "bias calibration: fewer than 2 force samples while monitoring");
  cal.add(Vec3(1, 1, 1), rates(0));
  EXPECT_TRUE(cal.finish(kNoiseMax_N, kStill_rad_s).ok);
}

}  // namespace
}  // namespace vsfc
