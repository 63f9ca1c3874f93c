// Plant::derivative_after_torque_change: the first stage of a tick without a right-hand side
// equals the right-hand side under the new torque, and it refuses where it does not apply.
#include <gtest/gtest.h>

#include "vsfc/io/case.hpp"
#include "vsfc/plant/plant.hpp"

namespace vsfc {
namespace {

const std::string kFig4 = std::string(VSFC_SOURCE_DIR) + "/cases/paper-fig4-sign.toml";

TEST(TorqueChange, MovesOnlyQddByTheInverseInertiaTimesTheChange) {
  for (const char* file : {"paper-fig4-sign.toml", "iiwa14-table.toml", "ur5-table.toml"}) {
    const Case c = load_case(std::string(VSFC_SOURCE_DIR) + "/cases/" + file);
    Plant plant(plant_description(c), plant_params(c));
    Eigen::VectorXd y = plant.equilibrium_state(3.0, start_seed(c, plant.model().description()));
    const int n = plant.dof();
    for (int i = 0; i < n; ++i) y[n + i] = 0.1 * (i + 1) - 0.3;  // moving, not at rest
    VecN tau0(n), tau1(n);
    for (int i = 0; i < n; ++i) tau0[i] = 2.0 - 0.5 * i, tau1[i] = tau0[i] + 3.0 * (i % 2 ? 1 : -1);
    Eigen::VectorXd f0(y.size()), f1(y.size()), g(y.size());
    plant.set_torque(tau0);
    ASSERT_EQ(plant.rhs(y.data(), f0.data()), 0);
    plant.set_torque(tau1);
    ASSERT_TRUE(plant.derivative_after_torque_change(y.data(), f0.data(), tau1 - tau0, g.data()))
        << file;
    ASSERT_EQ(plant.rhs(y.data(), f1.data()), 0);
    // Round-off of two solves with the same factor: q'' of order 10 rad/s^2.
    EXPECT_LE((g - f1).cwiseAbs().maxCoeff(), 1e-11 * (1 + f1.cwiseAbs().maxCoeff())) << file;
    // Another state than the latest right-hand side's: refused.
    Eigen::VectorXd y2 = y;
    y2[0] += 1e-6;
    EXPECT_FALSE(plant.derivative_after_torque_change(y2.data(), f0.data(), tau1 - tau0, g.data()));
    // A contact mode change since: refused.
    ASSERT_EQ(plant.rhs(y.data(), f1.data()), 0);
    plant.set_contact(plant.in_contact(), y);
    EXPECT_FALSE(plant.derivative_after_torque_change(y.data(), f0.data(), tau1 - tau0, g.data()));
  }
}

TEST(TorqueChange, RefusesWhereTheTorqueReachesOtherStates) {
  // A compliant sensor (the tool's acceleration follows q''), an analog filter (its input does),
  // a joint servo (the torque is its own).
  for (const std::vector<std::string>& set :
       {std::vector<std::string>{"tool.sensor=\"compliant\""},
        std::vector<std::string>{"measurement.filter=\"analog\""}}) {
    const Case c = load_case(kFig4, set);
    Plant plant(plant_description(c), plant_params(c));
    const Eigen::VectorXd y =
        plant.equilibrium_state(3.0, start_seed(c, plant.model().description()));
    Eigen::VectorXd f0(y.size()), g(y.size());
    ASSERT_EQ(plant.rhs(y.data(), f0.data()), 0);
    EXPECT_FALSE(plant.derivative_after_torque_change(y.data(), f0.data(), VecN::Ones(plant.dof()),
                                                      g.data()))
        << set[0];
  }
}

}  // namespace
}  // namespace vsfc
