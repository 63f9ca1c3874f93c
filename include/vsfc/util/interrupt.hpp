#pragma once
// SIGINT and SIGTERM as a request to stop, for the long commands (verify, optimize): while a
// StopOnSignal lives, the first signal only sets a flag that their loops poll, so they stop
// handing out work, let the running simulations finish and keep what they completed. A second
// signal takes the default action (the process ends at once; outputs keep their previous
// content, as after SIGKILL).
namespace vsfc {

class StopOnSignal {
 public:
  StopOnSignal();   ///< installs the handlers
  ~StopOnSignal();  ///< restores the previous ones
  StopOnSignal(const StopOnSignal&) = delete;
  StopOnSignal& operator=(const StopOnSignal&) = delete;
  /// A signal arrived (since construction).
  static bool requested();
  /// Its number (SIGINT, SIGTERM), 0 if none.
  static int signal_number();
  /// The exit status of a command stopped by it: 128 + the signal (130 SIGINT, 143 SIGTERM).
  static int exit_status();
  /// "SIGINT" or "SIGTERM".
  static const char* signal_name();
};

}  // namespace vsfc
