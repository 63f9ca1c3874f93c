#pragma once
// The RobotPort backends behind make_port (private to src/run).
#include <memory>
#include <string>

#include "vsfc/run/port.hpp"

namespace vsfc::detail {

/// The simulate plant in process; realtime: paced by the loop's clock (sim), else sim:max.
std::unique_ptr<RobotPort> make_sim_port(const Case& c, bool realtime);
/// Protocol v2 over UDP to the bridge at url (udp://HOST:PORT); throws InputError for a bad URL.
std::unique_ptr<RobotPort> make_udp_port(const std::string& url, const Case& c);
/// A log written by `vsfc run`, read whole now; throws InputError when it cannot be replayed
/// (also when its joint columns are not those of c's arm).
std::unique_ptr<RobotPort> make_replay_port(const std::string& path, const Case& c);

}  // namespace vsfc::detail
