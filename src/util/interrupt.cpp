#include "vsfc/util/interrupt.hpp"

#include <unistd.h>

#include <atomic>
#include <csignal>

namespace vsfc {

namespace {

std::atomic<int> g_signal{0};
static_assert(std::atomic<int>::is_always_lock_free, "the handler stores into it");
struct sigaction g_old_int {
}, g_old_term{};

void on_signal(int sig) {
  // Only async-signal-safe calls here: a store, sigaction(2) and write(2). Whichever signal
  // comes next gets the default action.
  g_signal.store(sig);
  struct sigaction dfl {};
  dfl.sa_handler = SIG_DFL;
  sigemptyset(&dfl.sa_mask);
  ::sigaction(SIGINT, &dfl, nullptr);
  ::sigaction(SIGTERM, &dfl, nullptr);
  static const char msg[] =
      "\nvsfc: stopping: no new work is started, the running simulations finish and what is done "
      "is kept (a second signal ends it at once)\n";
  (void)!::write(2, msg, sizeof msg - 1);
}

}  // namespace

StopOnSignal::StopOnSignal() {
  g_signal.store(0);
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = SA_RESTART;  // file writes and waits go on; the loops poll the flag
  ::sigaction(SIGINT, &sa, &g_old_int);
  ::sigaction(SIGTERM, &sa, &g_old_term);
}

StopOnSignal::~StopOnSignal() {
  ::sigaction(SIGINT, &g_old_int, nullptr);
  ::sigaction(SIGTERM, &g_old_term, nullptr);
}

bool StopOnSignal::requested() {
  return g_signal.load() != 0;
}

int StopOnSignal::signal_number() {
  return g_signal.load();
}

int StopOnSignal::exit_status() {
  return 128 + g_signal.load();
}

const char* StopOnSignal::signal_name() {
  switch (g_signal.load()) {
    case SIGINT:
      return "SIGINT";
    case SIGTERM:
      return "SIGTERM";
    default:
      return "a signal";
  }
}

}  // namespace vsfc
