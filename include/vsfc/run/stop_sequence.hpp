#pragma once
// The stop sequence of `vsfc run` (docs/runner.md, "The stop sequence"): the first trip unloads
// the contact (the controller keeps running with its force reference ramped to zero), then the
// robot holds; a sensor, link or robot fault holds at once. Never an automatic resume.
#include "vsfc/run/safety.hpp"

namespace vsfc {

/// True for the trips after which the controller's output cannot be trusted (a sensor, link or
/// robot fault): the sequence skips unloading.
inline bool holds_at_once(Trip t) {
  return t == Trip::kNonFinite || t == Trip::kStaleSensor || t == Trip::kSensorSaturated ||
         t == Trip::kPeerFault;
}

class StopSequence {
 public:
  /// unload_ticks: position ticks of the force ramp (run.unload_s / T_P); 0: no unloading.
  explicit StopSequence(long unload_ticks) : unload_ticks_(unload_ticks) {}

  /// This cycle's verdict of the limits (kNone: none failed). The first trip starts the
  /// sequence and is returned true; the controller must then begin unloading when unloading().
  /// A fault that holds at once, while unloading, cuts the unloading short.
  bool report(Trip t) {
    if (trip_ == Trip::kNone && t != Trip::kNone) {
      trip_ = t;
      // The last 3 cycles command zero force.
      left_ = !holds_at_once(t) && unload_ticks_ > 0 ? unload_ticks_ + 3 : 0;
      return true;
    }
    if (trip_ != Trip::kNone && holds_at_once(t)) left_ = 0;
    return false;
  }
  /// A stop that holds at once whatever it is (a replay mismatch, the link lost); true when it is
  /// the first trip.
  bool hold(Trip t) {
    if (trip_ != Trip::kNone) return false;
    trip_ = t;
    left_ = 0;
    return true;
  }

  Trip trip() const { return trip_; }
  bool tripped() const { return trip_ != Trip::kNone; }
  /// The controller's torque is still sent (running or unloading); false: COMMAND mode HOLD.
  bool commands_torque() const { return left_ != 0; }
  bool unloading() const { return tripped() && left_ > 0; }
  /// The log's phase: 0 running, 1 unloading, 2 holding.
  int phase() const { return !tripped() ? 0 : left_ != 0 ? 1 : 2; }
  /// At the end of a cycle after a trip: true while the sequence needs another cycle.
  bool next_cycle() { return left_ > 0 && --left_ > 0; }

 private:
  long unload_ticks_;
  Trip trip_ = Trip::kNone;
  long left_ = -1;  ///< cycles of unloading left; -1 running, 0 holding
};

}  // namespace vsfc
