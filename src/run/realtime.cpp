// Real-time setup: locked memory, SCHED_FIFO, the kernel's flavour (include/vsfc/run/realtime.hpp).
#include "vsfc/run/realtime.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <sched.h>
#include <sys/mman.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <vector>

#include "vsfc/util/errors.hpp"

namespace vsfc {

std::string apply_realtime(const std::string& mode, int prio) {
  if (mode == "off") return "off: normal scheduling, memory not locked";
  std::vector<std::string> failed, ok;
  if (::mlockall(MCL_CURRENT | MCL_FUTURE) == 0)
    ok.push_back("memory locked (mlockall)");
  else
    failed.push_back(fmt::format("mlockall refused ({})", std::strerror(errno)));
  sched_param sp{};
  sp.sched_priority = prio;
  if (::sched_setscheduler(0, SCHED_FIFO, &sp) == 0)
    ok.push_back(fmt::format("SCHED_FIFO priority {}", prio));
  else
    failed.push_back(
        fmt::format("SCHED_FIFO priority {} refused ({})", prio, std::strerror(errno)));
  std::ifstream rt("/sys/kernel/realtime");
  int flag = 0;
  const bool preempt_rt = rt && (rt >> flag) && flag == 1;
  std::string text =
      fmt::format("{}{}{}; kernel: {}", fmt::join(ok, ", "),
                  ok.empty() || failed.empty() ? "" : "; ", fmt::join(failed, ", "),
                  preempt_rt ? "PREEMPT_RT" : "not PREEMPT_RT (no /sys/kernel/realtime)");
  if (!failed.empty() && mode == "enforce")
    throw RuntimeFailure(fmt::format(
        "--rt enforce: {}. Grant the user real-time rights (e.g. '@realtime - rtprio 99' and "
        "'@realtime - memlock unlimited' in /etc/security/limits.conf) or use --rt warn",
        fmt::join(failed, ", ")));
  return text;
}

}  // namespace vsfc
