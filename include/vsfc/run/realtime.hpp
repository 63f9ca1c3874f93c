#pragma once
// Real-time setup of the calling thread, shared by `vsfc run` and `vsfc plant` (--rt).
#include <string>

namespace vsfc {

/// --rt: enforce | warn | off. Locks memory (mlockall) and puts the calling thread under
/// SCHED_FIFO at prio; returns what was obtained in words. enforce throws RuntimeFailure with the
/// remedy when the system refuses.
std::string apply_realtime(const std::string& mode, int prio);

}  // namespace vsfc
