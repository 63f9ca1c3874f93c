// The session's configuration hash and the real-time profiles (include/vsfc/run/run_config.hpp).
#include "vsfc/run/run_config.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "vsfc/case/assemble.hpp"
#include "vsfc/control/controller.hpp"
#include "vsfc/run/protocol.hpp"
#include "vsfc/util/errors.hpp"

namespace vsfc {

uint64_t case_config_hash(const Case& c, const char* interface) {
  // The model checks 1..kMaxDof joints, and every such arm fits the protocol (protocol.cpp).
  const RobotModel m(robot_description(c));
  const ControllerParams p = controller_params(c);
  const int n = m.dof();
  proto::JointArray tau{}, qd{};
  for (int i = 0; i < n; ++i) {
    tau[static_cast<size_t>(i)] = m.description().joints[static_cast<size_t>(i)].tau_max_N_m;
    qd[static_cast<size_t>(i)] = m.description().joints[static_cast<size_t>(i)].qd_max_rad_s;
  }
  const std::string mode = interface ? interface : c.robot.interface;
  return proto::config_hash(n, static_cast<uint64_t>(std::llround(p.T_P() * 1e9)), p.divider,
                            tau.data(), qd.data(), mode == "joint_position");
}

void apply_profile(Case& c, const std::string& profile) {
  if (profile == "strict") return;
  if (profile != "soft")
    throw InputError(fmt::format("--profile {}: allowed: strict, soft", profile));
  const long ticks =
      static_cast<long>(std::ceil(kSoftTimeout_s / controller_params(c).T_P() - 1e-9));
  c.run.state_timeout_ticks = std::max(c.run.state_timeout_ticks, ticks);
  c.run.command_valid_ticks = std::max(c.run.command_valid_ticks, ticks);
  if (c.run.state_timeout_ticks > 1000 || c.run.command_valid_ticks > 1000)
    throw InputError(fmt::format(
        "--profile soft: {} s is {} position ticks at T_P = {} s, more than the 1000 a timeout may "
        "have (run.state_timeout_ticks, run.command_valid_ticks)",
        kSoftTimeout_s, ticks, controller_params(c).T_P()));
}

}  // namespace vsfc
