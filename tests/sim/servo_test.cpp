// The joint servo of an arm that takes set-points (robot.interface = "joint_position"): with
// the servo's model equal to the arm's (no friction, no payload, no contact) every joint is the
// linear loop e'' + 2 zeta w e' + w^2 e = 0, whose step response the plant must reproduce; the
// set-point delay shifts the response by whole ticks; bad servo keys are refused naming them.
#include <gtest/gtest.h>

#include <cmath>

#include "vsfc/io/case.hpp"
#include "vsfc/model/builtin.hpp"
#include "vsfc/plant/plant.hpp"
#include "vsfc/sim/simulator.hpp"

namespace vsfc {
namespace {

TEST(JointServo, StepResponseIsTheCriticallyDampedSecondOrderLoop) {
  // zeta = 1: e(t) = e0 (1 + w t) exp(-w t), whose 2% time is w t = 5.834 (the 4 / (zeta w)
  // rule is the envelope of an underdamped loop). RK4 at dt = 1e-4 s on w = 2 pi 5 rad/s has a
  // local error ~ (w dt)^5 ~ 1e-11: 1e-7 rad on a 0.02 rad step is round-off and RK4 only.
  const RobotDescription arm = puma560_description();
  PlantParams p;
  p.tool.sensor = ToolSensorParams::Sensor::kRigid;
  p.dynamics.friction = false;
  p.contact.surface_point_W_m = Eigen::Vector3d(0, 0, -10);  // far below: no contact
  p.servo.enabled = true;
  p.servo.omega_rad_s = 2 * M_PI * 5;
  p.servo.zeta = 1.0;
  Plant plant(arm, p, &arm);
  const int n = plant.dof();
  const VecN q0 = puma_pose("qn");
  VecN step(n);
  step << 0.02, -0.01, 0.015, 0.02, -0.02, 0.01;
  plant.set_setpoint(q0 + step, VecN::Zero(n), 0.0);
  Eigen::VectorXd y = Eigen::VectorXd::Zero(plant.state_size());
  y.head(n) = q0;
  const double w = p.servo.omega_rad_s, dt = 1e-4;
  Eigen::VectorXd k1(y.size()), k2(y.size()), k3(y.size()), k4(y.size()), x(y.size());
  double t = 0, worst = 0, t2 = -1;
  for (int i = 0; i < 4000; ++i) {
    ASSERT_EQ(plant.rhs(t, y.data(), k1.data()), 0);
    x = y + 0.5 * dt * k1;
    plant.rhs(t + 0.5 * dt, x.data(), k2.data());
    x = y + 0.5 * dt * k2;
    plant.rhs(t + 0.5 * dt, x.data(), k3.data());
    x = y + dt * k3;
    plant.rhs(t + dt, x.data(), k4.data());
    y += dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
    t += dt;
    const double shape = (1 + w * t) * std::exp(-w * t);
    const VecN e = q0 + step - y.head(n);
    worst = std::max(worst, (e - step * shape).cwiseAbs().maxCoeff());
    if (t2 < 0 && e.cwiseAbs().maxCoeff() <= 0.02 * step.cwiseAbs().maxCoeff()) t2 = t;
  }
  EXPECT_LT(worst, 1e-7);
  EXPECT_NEAR(t2 * w, 5.834, 0.01);  // 2% time: 5.834 / w = 0.186 s at 5 Hz
}

TEST(JointServo, SetpointDelayShiftsTheResponseByWholeTicks) {
  // Two arms out of contact, one given a set-point step at tick 0: with a delay of 3 ticks both
  // move the same (bit for bit) for 3 ticks, and apart from the 4th.
  const std::vector<std::string> sets = {
      "robot.interface=\"joint_position\"", "robot.servo_delay_s=" + std::to_string(3 * 0.0106 / 6),
      "simulate.start=\"approach\"", "simulate.approach_height_m=0.01"};
  const Case c = load_case(VSFC_SOURCE_DIR "/cases/paper-fig4-sign.toml", sets);
  SampledPlant a(c), b(c);
  const int n = a.plant().dof();
  const VecN q0 = Eigen::Map<const Eigen::VectorXd>(a.y(), n);
  for (long k = 0; k < 6; ++k) {
    bool sat = false;
    a.measure(k, sat);
    b.measure(k, sat);
    const VecN qa = Eigen::Map<const Eigen::VectorXd>(a.y(), n);
    const VecN qb = Eigen::Map<const Eigen::VectorXd>(b.y(), n);
    if (k <= 3) {
      EXPECT_EQ(qa, qb) << k;
    } else {
      EXPECT_GT((qa - qb).cwiseAbs().maxCoeff(), 1e-9) << k;
    }
    a.apply_setpoint(q0, VecN::Zero(n));
    b.apply_setpoint(q0 + VecN::Constant(n, 0.01), VecN::Zero(n));
    a.advance(k);
    b.advance(k);
  }
  EXPECT_THROW(a.apply(VecN::Zero(n)), InputError);  // it takes set-points only
}

TEST(JointServo, BadServoKeysAreRefusedNamingTheKey) {
  const std::string file = VSFC_SOURCE_DIR "/cases/paper-fig4-sign.toml";
  auto error_of = [&](const std::vector<std::string>& sets) -> std::string {
    try {
      const Case c = load_case(file, sets);
      SampledPlant sp(c);
      (void)controller_params(c);
    } catch (const InputError& e) {
      return e.what();
    }
    return "";
  };
  const std::string jp = "robot.interface=\"joint_position\"";
  EXPECT_NE(error_of({"robot.interface=\"velocity\""}).find("robot.interface"), std::string::npos);
  for (const char* bad : {"robot.servo_bandwidth_hz=0", "robot.servo_bandwidth_hz=2000",
                          "robot.servo_damping=-1", "robot.servo_delay_s=2"}) {
    const std::string e = error_of({jp, bad});
    const std::string key = std::string(bad).substr(0, std::string(bad).find('='));
    EXPECT_NE(e.find(key), std::string::npos) << bad << ": " << e;
  }
  // Not a whole number of position periods (1.767 ms).
  const std::string e = error_of({jp, "robot.servo_delay_s=0.001"});
  EXPECT_NE(e.find("robot.servo_delay_s"), std::string::npos) << e;
  EXPECT_NE(e.find("whole multiple"), std::string::npos) << e;
  const std::string g = error_of({jp, "controller.ik_gain_1_per_s=[10, 10, 1000, 10, 10, 10]"});
  EXPECT_NE(g.find("controller.ik_gain_1_per_s[3]"), std::string::npos) << g;
  // Continuous mode models torques only.
  Case cc = load_case(file, {jp, "simulate.mode=\"continuous\""});
  try {
    simulate(cc);
    ADD_FAILURE() << "no error";
  } catch (const InputError& x) {
    EXPECT_NE(std::string(x.what()).find("robot.interface"), std::string::npos) << x.what();
  }
}

}  // namespace
}  // namespace vsfc
