#pragma once
// What a host and a bridge must agree on before a session: the configuration hash of protocol
// v2 and the real-time profile's timeouts (docs/runner.md, docs/protocol.md). Shared by `vsfc
// run` and `vsfc plant`.
#include <cstdint>
#include <string>

#include "vsfc/case/case.hpp"

namespace vsfc {

/// The configuration hash of protocol v2 for a case: its arm's joint count n (1..kMaxDof), the
/// periods, the n torque and n speed limits, and the command mode of robot.interface (or of
/// `interface`, "torque" or "joint_position", when given: a refusal can then tell a mode mismatch
/// from other differences). Throws InputError for an arm the case cannot describe (as
/// robot_description does).
uint64_t case_config_hash(const Case& c, const char* interface = nullptr);
/// The other interface than the case's ("torque" <-> "joint_position"), for those messages.
inline const char* other_interface(const Case& c) {
  return c.robot.interface == "torque" ? "joint_position" : "torque";
}

/// Real-time profiles (docs/runner.md), the timing a link must keep. `strict` (the default, for
/// an arm): the case's run.state_timeout_ticks and run.command_valid_ticks as written (3 and 10
/// ticks by default: 5.3 and 17.7 ms). `soft` (a host that is not real time: a laptop, a VM,
/// CI): both raised to at least kSoftTimeout_s. The host states its timeouts in HELLO; a bridge
/// refuses a watchdog longer than its own profile allows.
constexpr double kSoftTimeout_s = 0.25;
/// Applies a profile to the case's timeouts; throws InputError for an unknown name.
void apply_profile(Case& c, const std::string& profile);

}  // namespace vsfc
