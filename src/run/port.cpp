// make_port: the --robot URL to its backend (include/vsfc/run/port.hpp).
#include "vsfc/run/port.hpp"

#include <fmt/format.h>

#include "backends.hpp"
#include "vsfc/util/errors.hpp"

namespace vsfc {

std::unique_ptr<RobotPort> make_port(const std::string& url, const Case& c) {
  if (url == "sim") return detail::make_sim_port(c, true);
  if (url == "sim:max") return detail::make_sim_port(c, false);
  if (url.rfind("udp://", 0) == 0) return detail::make_udp_port(url, c);
  if (url.rfind("replay:", 0) == 0) return detail::make_replay_port(url.substr(7), c);
  throw InputError(
      fmt::format("--robot {}: expected sim, sim:max, udp://HOST:PORT or replay:LOG", url));
}

}  // namespace vsfc
