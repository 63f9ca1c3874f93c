#pragma once
// The run log (docs/runner.md, "The log"): simulate's trajectory columns and the runner's own,
// one record per cycle, written by a thread of normal priority so that the loop never blocks on
// I/O; and the ring of the last cycles that a trip dumps to LOG.fault.csv.
#include <algorithm>
#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "vsfc/sim/simulator.hpp"
#include "vsfc/util/output.hpp"

namespace vsfc {

/// One cycle's log record: the trajectory row and the runner's own columns.
struct RunRecord {
  TrajectoryRow row;
  long cycle = 0;
  uint64_t robot_tick = 0;
  uint32_t state_seq = 0, ft_seq = 0, status = 0;
  std::array<double, 3> wrench{};  ///< force as delivered, sensor frame, N
  double wake_us = 0, compute_us = 0, rtt_us = 0;
  long missed = 0;  ///< robot ticks skipped before this state
  int trip = 0;     ///< Trip code, from the cycle that trips on
  int phase = 0;    ///< 0 running, 1 unloading, 2 holding, 3 link lost (repeats the last state)
};

/// The CSV header line of a run log of an arm with `joints` joints (no newline): simulate's
/// columns, then the runner's.
std::string run_record_header(int joints);
/// Appends r as one CSV line (with its newline).
void append_run_record(std::string& out, const RunRecord& r);

/// The log: the loop pushes records into a preallocated single-producer single-consumer ring;
/// a writer thread of normal priority formats them and appends them to LOG.partial (an
/// OutputFile, Temp::Partial), handing every batch to the kernel at once (a killed process loses
/// no row it formatted) and fsyncing every 200 ms (a crash of the machine loses at most that).
/// A normal end renames LOG.partial to LOG; any other end leaves it, and LOG keeps the previous
/// run. An empty path: no log, push() does nothing.
class LogWriter {
 public:
  /// Writes header_comment (its own '#' lines) and the column header, synced, and starts the
  /// writer thread. Throws InputError / RuntimeFailure when the log cannot be written.
  LogWriter(const std::string& path, const std::string& header_comment, int joints,
            size_t capacity);
  /// Without finish() (an exception): the rows written so far stay in LOG.partial.
  ~LogWriter();
  LogWriter(const LogWriter&) = delete;
  LogWriter& operator=(const LogWriter&) = delete;
  /// Real-time side: never blocks, never allocates; a full ring drops and counts.
  void push(const RunRecord& r) {
    if (!out_) return;
    const size_t h = head_.load(std::memory_order_relaxed);
    if (h - tail_.load(std::memory_order_acquire) >= ring_.size()) {
      ++dropped_;
      return;
    }
    ring_[h % ring_.size()] = r;
    head_.store(h + 1, std::memory_order_release);
  }
  long dropped() const { return dropped_; }
  /// Drains everything, appends the trailer (a '#' line: how the run ended), syncs and renames
  /// LOG.partial to LOG. Idempotent.
  void finish(const std::string& trailer = "");
  /// Where the rows are being written (LOG.partial, or LOG itself for a device or a FIFO).
  std::string writing_path() const { return out_ ? out_->writing_path() : ""; }

 private:
  void stop_thread();
  void drain();

  std::unique_ptr<OutputFile> out_;
  std::vector<RunRecord> ring_;
  std::atomic<size_t> head_{0}, tail_{0};
  std::atomic<bool> done_{false}, failed_{false};
  bool finished_ = false;
  long dropped_ = 0;
  std::thread thread_;
};

/// The last n records, kept by the loop (copies into storage allocated up front) for the fault
/// dump.
class RecordRing {
 public:
  explicit RecordRing(size_t n) : v_(n) {}
  void push(const RunRecord& r) { v_[count_++ % v_.size()] = r; }
  /// The kept records, oldest first, as CSV lines.
  void append_csv(std::string& out) const {
    const size_t n = std::min(count_, v_.size());
    for (size_t i = count_ - n; i < count_; ++i) append_run_record(out, v_[i % v_.size()]);
  }

 private:
  std::vector<RunRecord> v_;
  size_t count_ = 0;
};

}  // namespace vsfc
