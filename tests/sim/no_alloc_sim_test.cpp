// No heap allocation in the plant's right-hand side, its root function, or the controller's step,
// once they are built and warmed up.
#include <gtest/gtest.h>

#include "common/alloc_counter.hpp"
#include "vsfc/control/controller.hpp"
#include "vsfc/io/case.hpp"
#include "vsfc/plant/plant.hpp"
#include "vsfc/sim/continuous.hpp"
#include "vsfc/sim/simulator.hpp"

namespace vsfc {
namespace {

TEST(NoAlloc, PlantRhsAndControllerStep) {
  for (const char* sensor : {"compliant", "rigid"}) {
    for (const char* filter : {"digital", "analog"}) {
      const Case c = load_case(
          std::string(VSFC_SOURCE_DIR) + "/cases/paper-fig4-sign.toml",
          {std::string("tool.sensor=") + sensor, std::string("measurement.filter=") + filter,
           "environment.tangential=coulomb"});
      Plant plant(plant_description(c), plant_params(c));
      const RobotModel nominal(nominal_description(c));
      HybridController ctl(nominal, controller_params(c));
      const VecN q_guess = start_seed(c, plant.model().description());
      Eigen::VectorXd y = plant.equilibrium_state(3.0, q_guess), ydot(plant.state_size());
      double g[Plant::kNumRoots];
      const ControllerInput in = ideal_input(plant, y.data());
      ctl.reset(in);
      ctl.step(in);  // warm-up
      long n;
      {
        test::AllocationGuard guard;
        for (int k = 0; k < 20; ++k) {
          plant.set_torque(ctl.step(in));
          plant.rhs(y.data(), ydot.data());
          plant.roots(y.data(), g);
        }
        n = test::allocations_counted();
      }
      EXPECT_EQ(n, 0) << sensor << ", " << filter;
    }
  }
}

TEST(NoAlloc, AWholeSampledTickWithTheExplicitIntegrator) {
  // measure, controller step, apply and the integration to the next tick (Bogacki-Shampine or
  // Dormand-Prince, with its root checks), after a few warm-up ticks.
  for (const char* method : {"bs3", "dopri5"}) {
    const Case c = load_case(std::string(VSFC_SOURCE_DIR) + "/cases/paper-fig4-compliant.toml",
                             {std::string("simulate.integrator=\"") + method + "\""});
    SampledPlant sp(c);
    const RobotModel nominal(nominal_description(c));
    HybridController ctl(nominal, sp.params());
    bool sat = false;
    long k = 0;
    auto tick = [&] {
      const ControllerInput& in = sp.measure(k, sat);
      if (k == 0) ctl.reset(in);
      ctl.step(in);
      sp.apply(ctl);
      sp.advance(k++);
    };
    for (int i = 0; i < 30; ++i) tick();
    long n;
    {
      test::AllocationGuard guard;
      for (int i = 0; i < 60; ++i) tick();
      n = test::allocations_counted();
    }
    EXPECT_EQ(n, 0) << method;
    EXPECT_EQ(std::string(sp.counters().method), method);
  }
}

TEST(NoAlloc, JointServoRhsSetpointAndControllerStep) {
  // The joint-position interface: the controller's set-points, the plant's servo in its
  // right-hand side (with the ramp's time), and the sampled plant's delay line.
  for (const char* delay : {"0", "0.0053"}) {
    const Case c = load_case(
        std::string(VSFC_SOURCE_DIR) + "/cases/paper-fig4-sign.toml",
        {"robot.interface=\"joint_position\"", std::string("robot.servo_delay_s=") + delay});
    SampledPlant sp(c);
    Plant& plant = sp.plant();
    const RobotModel nominal(nominal_description(c));
    HybridController ctl(nominal, sp.params());
    Eigen::VectorXd y = Eigen::Map<const Eigen::VectorXd>(sp.y(), plant.state_size());
    Eigen::VectorXd ydot(plant.state_size());
    double g[Plant::kNumRoots];
    const ControllerInput in = ideal_input(plant, y.data());
    ctl.reset(in);
    ctl.step(in);  // warm-up
    sp.apply(ctl);
    long n;
    {
      test::AllocationGuard guard;
      for (int k = 0; k < 20; ++k) {
        ctl.step(in);
        sp.apply(ctl);
        plant.rhs(1e-4 * k, y.data(), ydot.data());
        plant.roots(y.data(), g);
      }
      n = test::allocations_counted();
    }
    EXPECT_EQ(n, 0) << "delay " << delay;
  }
}

TEST(NoAlloc, ContinuousModelRhsAndRoots) {
  // Sign law with all axes sliding: the equivalent control solves its small system in place.
  Case c = load_case(std::string(VSFC_SOURCE_DIR) + "/cases/paper-fig4-sign.toml",
                     {"simulate.mode=continuous"});
  c.measurement.filter = "digital";
  Plant plant(plant_description(c), plant_params(c));
  const RobotModel nominal(nominal_description(c));
  ControllerParams params = controller_params(c);
  HybridController ctl(nominal, params);
  const VecN q_guess = start_seed(c, plant.model().description());
  const Eigen::VectorXd yp = plant.equilibrium_state(3.0, q_guess);
  ContinuousModel m(plant, ctl);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(m.size()), xdot(m.size());
  x.head(plant.state_size()) = yp;
  x.tail<3>() = params.R_K.transpose() * plant.contact_force(yp.data());
  ctl.reset(ideal_input(plant, yp.data()));
  m.reset_modes(0.0, x.data(), 1e-9);
  double g[ContinuousModel::kNumRoots];
  m.rhs(0.0, x.data(), xdot.data());  // warm-up
  long n;
  {
    test::AllocationGuard guard;
    for (int k = 0; k < 20; ++k) {
      m.rhs(0.01 * k, x.data(), xdot.data());
      m.roots(0.01 * k, x.data(), g);
    }
    n = test::allocations_counted();
  }
  EXPECT_EQ(n, 0);
  EXPECT_TRUE(xdot.allFinite());
}

}  // namespace
}  // namespace vsfc
