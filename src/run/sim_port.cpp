// The in-process sim port: the simulate plant behind the RobotPort interface.
#include <memory>

#include "backends.hpp"
#include "vsfc/control/controller.hpp"
#include "vsfc/sim/simulator.hpp"

namespace vsfc {
namespace {

/// The simulate plant in process: `simulate` and `run --robot sim` differ only in pacing.
class SimPort : public RobotPort {
 public:
  SimPort(const Case& c, bool realtime) : sp_(c), monitor_(c), realtime_(realtime) {}
  void open() override {}
  bool read(RobotState& s, int64_t) override {
    bool sat = false;
    const ControllerInput& in = enabled_ ? sp_.measure(k_, sat) : monitor_.measure(mk_++, sat);
    s.tick = tick_++;
    s.q = in.q;
    s.qd = in.qd;
    if (in.force_sample) {
      ++ft_;
      for (int i = 0; i < 3; ++i) s.wrench[static_cast<size_t>(i)] = in.force_S[i];
    }
    s.ft_seq = ft_;
    s.status = (enabled_ ? proto::kEnabled : proto::kMonitoring) | (sat ? proto::kFtSaturated : 0u);
    s.rx_ns = proto::now_ns();
    return true;
  }
  void enable() override { enabled_ = true; }
  void write(const RobotCommand& cmd) override {
    if (!enabled_) return;
    if (!sp_.joint_position()) {
      sp_.apply(cmd.tau);
    } else if (cmd.mode == proto::Mode::kPosition) {
      sp_.apply_setpoint(cmd.q_d, cmd.qd_d);
    } else {  // HOLD: the arm's servo holds the measured position at rest
      const int n = sp_.plant().dof();
      q_hold_ = Eigen::Map<const Eigen::VectorXd>(sp_.y(), n);
      sp_.apply_setpoint(q_hold_, VecN::Zero(n));
    }
    sp_.advance(k_++);
  }
  bool stop(uint32_t) override { return true; }
  // In real time the loop sleeps to its schedule (it did between monitoring reads too).
  Pacing pacing() const override { return realtime_ ? Pacing::kHostClock : Pacing::kNone; }
  std::string name() const override {
    return realtime_ ? "sim (real time)" : "sim (as fast as possible)";
  }

 private:
  SampledPlant sp_, monitor_;
  VecN q_hold_;
  bool realtime_, enabled_ = false;
  long k_ = 0, mk_ = 0;
  uint64_t tick_ = 0;
  uint32_t ft_ = 0;
};

}  // namespace

std::unique_ptr<RobotPort> detail::make_sim_port(const Case& c, bool realtime) {
  return std::make_unique<SimPort>(c, realtime);
}

}  // namespace vsfc
