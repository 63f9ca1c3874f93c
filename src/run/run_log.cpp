// The run log and its writer thread (include/vsfc/run/run_log.hpp).
#include "vsfc/run/run_log.hpp"

#include <fmt/format.h>

#include <chrono>
#include <cstdio>

#include "vsfc/util/errors.hpp"

namespace vsfc {

std::string run_record_header(int joints) {
  return trajectory_csv_header(joints) +
         ",cycle,robot_tick,state_seq,ft_seq,status,wrench_S_x_N,wrench_S_y_N,wrench_S_z_N,"
         "wake_latency_us,compute_us,round_trip_us,missed_ticks,phase,trip";
}

void append_run_record(std::string& out, const RunRecord& r) {
  append_trajectory_row(out, r.row);
  out += fmt::format(",{},{},{},{},{},{},{},{},{:.3f},{:.3f},{:.3f},{},{},{}\n", r.cycle,
                     r.robot_tick, r.state_seq, r.ft_seq, r.status, r.wrench[0], r.wrench[1],
                     r.wrench[2], r.wake_us, r.compute_us, r.rtt_us, r.missed, r.phase, r.trip);
}

LogWriter::LogWriter(const std::string& path, const std::string& header_comment, int joints,
                     size_t capacity)
    : ring_(capacity) {
  if (path.empty()) return;
  out_ = std::make_unique<OutputFile>(path, "--log", OutputFile::Temp::Partial);
  out_->write(header_comment + run_record_header(joints) + "\n");
  if (!out_->sync()) throw RuntimeFailure(fmt::format("--log {}: cannot write", path));
  thread_ = std::thread([this] { drain(); });
}

LogWriter::~LogWriter() {
  stop_thread();
}

void LogWriter::finish(const std::string& trailer) {
  if (!out_ || finished_) return;
  stop_thread();
  finished_ = true;
  if (failed_)
    throw RuntimeFailure(fmt::format("--log {}: writing the log failed", out_->target()));
  out_->write(trailer);
  out_->commit();
}

void LogWriter::stop_thread() {
  done_ = true;
  if (thread_.joinable()) thread_.join();
}

void LogWriter::drain() {
  std::string buf;
  std::FILE* f = out_->stream();
  auto last_sync = std::chrono::steady_clock::now();
  for (;;) {
    const size_t h = head_.load(std::memory_order_acquire);
    size_t t = tail_.load(std::memory_order_relaxed);
    buf.clear();
    while (t < h) {
      append_run_record(buf, ring_[t % ring_.size()]);
      ++t;
      tail_.store(t, std::memory_order_release);
    }
    if (!buf.empty() &&
        (std::fwrite(buf.data(), 1, buf.size(), f) != buf.size() || std::fflush(f) != 0))
      failed_ = true;
    const auto now = std::chrono::steady_clock::now();
    if (now - last_sync > std::chrono::milliseconds(200)) {
      if (!out_->sync()) failed_ = true;  // what is on disk survives a crash of the machine
      last_sync = now;
    }
    if (done_ && tail_.load() == head_.load()) return;
    if (t == h) std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
}

}  // namespace vsfc
