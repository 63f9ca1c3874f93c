// The replay port: a log written by `vsfc run` fed back through the controller.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <memory>

#include "backends.hpp"
#include "log_table.hpp"
#include "vsfc/case/assemble.hpp"
#include "vsfc/util/errors.hpp"

namespace vsfc {
namespace {

/// A recorded run fed back through the controller; the loop compares its commands with the log.
class ReplayPort : public RobotPort {
 public:
  /// Reads the whole log up front, so a cycle only copies one recorded state. The log must have
  /// the case's joint count (joints, 1..kMaxDof).
  ReplayPort(const std::string& path, int joints) : path_(path), joints_(joints) {
    const detail::LogTable t = detail::read_log_table(path, &warnings_);
    for (const char* k : {"robot_tick", "ft_seq", "wrench_S_x_N", "status"})
      if (!t.has(k))
        throw InputError(
            fmt::format("{}: column {} missing; replay needs a log written by vsfc run", path, k));
    if (t.joints != joints)
      throw InputError(
          fmt::format("--robot replay:{}: the log has {} joint columns (q1_rad .. q{}_rad); the "
                      "case's arm has {} "
                      "joints, so the log must have exactly {}",
                      path, t.joints, t.joints, joints, joints));
    for (size_t r = 0; r < t.rows.size(); ++r) {
      if (t.get(r, "phase", 0) == 3) continue;  // link lost: no state arrived in that cycle
      const TrajectoryRow row = detail::row_of(t, r);
      RobotState st;
      st.tick = static_cast<uint64_t>(t.get(r, "robot_tick"));
      st.ft_seq = static_cast<uint32_t>(t.get(r, "ft_seq"));
      st.status = static_cast<uint32_t>(t.get(r, "status")) & ~proto::kMonitoring;
      st.q = row.q, st.qd = row.qd;
      for (int a = 0; a < 3; ++a)
        st.wrench[static_cast<size_t>(a)] =
            t.get(r, fmt::format("wrench_S_{}_N", detail::kAxis[a]));
      states_.push_back(st);
      taus_.push_back(row.tau);
    }
  }
  void open() override {}
  bool read(RobotState& s, int64_t) override {
    if (i_ >= states_.size()) return false;
    s = states_[i_];
    s.rx_ns = proto::now_ns();
    logged_tau_ = taus_[i_++];
    return true;
  }
  void enable() override {}
  void write(const RobotCommand& cmd) override {
    for (int i = 0; i < joints_; ++i)
      max_diff_ = std::max(max_diff_, std::abs(cmd.tau[i] - logged_tau_[i]));
  }
  bool stop(uint32_t) override { return true; }
  Pacing pacing() const override { return Pacing::kNone; }
  bool recorded() const override { return true; }
  double max_command_diff_N_m() const override { return max_diff_; }
  std::vector<std::string> warnings() const override { return warnings_; }
  std::string name() const override { return "replay:" + path_; }

 private:
  std::vector<std::string> warnings_;
  std::string path_;
  int joints_ = 0;
  std::vector<RobotState> states_;
  std::vector<VecN> taus_;
  size_t i_ = 0;
  VecN logged_tau_;
  double max_diff_ = 0;
};

}  // namespace

std::unique_ptr<RobotPort> detail::make_replay_port(const std::string& path, const Case& c) {
  return std::make_unique<ReplayPort>(path, static_cast<int>(robot_description(c).joints.size()));
}

}  // namespace vsfc
