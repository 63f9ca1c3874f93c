#include "vsfc/sim/simulator.hpp"

#include <fmt/compile.h>
#include <fmt/format.h>

#include <Eigen/Dense>
#include <Eigen/Eigenvalues>
#include <chrono>
#include <cmath>
#include <deque>
#include <memory>
#include <nlohmann/json.hpp>

#include "cvode.hpp"
#include "erk.hpp"
#include "vsfc/sim/continuous.hpp"
#include "vsfc/util/output.hpp"

namespace vsfc {

namespace {

int rhs_cb(sunrealtype t, N_Vector y, N_Vector ydot, void* ud) {
  return static_cast<Plant*>(ud)->rhs(t, N_VGetArrayPointer(y), N_VGetArrayPointer(ydot));
}

int root_cb(sunrealtype, N_Vector y, sunrealtype* g, void* ud) {
  static_cast<Plant*>(ud)->roots(N_VGetArrayPointer(y), g);
  return 0;
}

int erk_rhs(double t, const double* y, double* ydot, void* ud) {
  return static_cast<Plant*>(ud)->rhs(t, y, ydot);
}

void erk_roots(double, const double* y, double* g, void* ud) {
  static_cast<Plant*>(ud)->roots(y, g);
}

/// A difference-quotient Jacobian of the plant, reused across control ticks. CVODE evaluates the
/// Jacobian after every CVodeReInit (once per tick); modified Newton needs only an approximation,
/// so a cached one is refreshed every `refresh` ticks, after a contact event, and whenever CVODE
/// asks twice within one tick (a convergence failure).
}  // namespace

struct JacobianCache {
  Plant* plant = nullptr;
  Eigen::MatrixXd J;
  Eigen::EigenSolver<Eigen::MatrixXd> eig;  ///< sized once: the stiffness check allocates nothing
  Eigen::VectorXd y, f1, scale;
  long tick = -1, cached_tick = -1000000, refresh = 20, fresh = 0;
  int calls_this_tick = 0;
  bool valid = false;
};

namespace {

/// The difference-quotient Jacobian of the plant at (t, y) with f0 = f(t, y), into c.J.
bool fd_jacobian(Plant& plant, JacobianCache& c, double t, const double* y0, const double* f0) {
  const long n = static_cast<long>(c.J.rows());
  for (long i = 0; i < n; ++i) c.y[i] = y0[i];
  for (long j = 0; j < n; ++j) {
    const double inc = 1.5e-8 * std::max(std::abs(y0[j]), c.scale[j]);
    c.y[j] = y0[j] + inc;
    if (plant.rhs(t, c.y.data(), c.f1.data()) != 0) return false;
    c.J.col(j) = (c.f1 - Eigen::Map<const Eigen::VectorXd>(f0, n)) / inc;
    c.y[j] = y0[j];
  }
  return true;
}

/// True when the plant at (t, y) is too stiff for explicit steps of the position period TP to pay:
/// rho(J) TP > 2.5 (see SampledPlant::stiff_plant). f0: scratch of the state's size.
bool stiff_at(Plant& plant, JacobianCache& c, double t, const double* y, Eigen::VectorXd& f0,
              double TP) {
  if (plant.rhs(t, y, f0.data()) != 0) return false;
  if (!fd_jacobian(plant, c, t, y, f0.data())) return false;
  c.eig.compute(c.J, /*computeEigenvectors=*/false);
  if (c.eig.info() != Eigen::Success) return false;
  return c.eig.eigenvalues().cwiseAbs().maxCoeff() * TP > 2.5;
}

int jac_cb(sunrealtype t, N_Vector y, N_Vector fy, SUNMatrix Jm, void* ud, N_Vector, N_Vector,
           N_Vector) {
  Plant* plant = static_cast<Plant*>(ud);
  JacobianCache& c = *plant->jacobian_cache;
  ++c.calls_this_tick;
  const long n = static_cast<long>(c.J.rows());
  double* J = SUNDenseMatrix_Data(Jm);
  if (!c.valid || c.tick - c.cached_tick >= c.refresh || c.calls_this_tick > 1) {
    if (!fd_jacobian(*plant, c, t, N_VGetArrayPointer(y), N_VGetArrayPointer(fy))) return 1;
    c.valid = true;
    c.cached_tick = c.tick;
    ++c.fresh;
  }
  std::copy(c.J.data(), c.J.data() + n * n, J);  // both column-major
  return 0;
}

std::string state_text(const double* y, int n) {
  std::string s;
  for (int i = 0; i < n; ++i)
    s += fmt::format("{}{}", i ? ", " : "", std::isnan(y[i]) ? "nan" : fmt::format("{:.6g}", y[i]));
  return s;
}

/// Analysis quantities just after a force-loop update (one-sided, t_k+), all from the plant's
/// right-hand side with the new held torque: V' = h^T h' in the continuous-time form of h
/// (docs/theory.md, with the controller's h, w, z and filtered force, the true contact force
/// standing in for f_m), and the position loop's task-frame tracking error rates e' and e''.
struct UpdateAnalysis {
  double V_dot = std::nan("");
  Vec3 e_dot = Vec3::Constant(std::nan("")), e_ddot = Vec3::Constant(std::nan(""));
};

UpdateAnalysis analyse_update(Plant& plant, RobotData& pdata, const HybridController& ctl,
                              const double* y, double t, const double* ydot_known,
                              Eigen::VectorXd& ydot) {
  UpdateAnalysis out;
  const ControllerParams& p = ctl.params();
  const ControllerSnapshot& s = ctl.snapshot();
  if (ydot_known)  // the integrator's first stage of the coming tick: no right-hand side
    ydot = Eigen::Map<const Eigen::VectorXd>(ydot_known, plant.state_size());
  else if (plant.rhs(y, ydot.data()) != 0)
    return out;
  const Vec3 fm = p.R_K.transpose() * plant.contact_force(y);
  const Vec3 fmd = p.R_K.transpose() * plant.contact_force_rate(y, ydot.data());  // exact
  Vec3 f_d, f_d_dot;
  ctl.reference(t, f_d, f_d_dot);
  // Task-frame velocity and acceleration of the arm's tool point.
  const int dof = plant.dof();
  const VecN q = Eigen::Map<const Eigen::VectorXd>(y, dof),
             qd = Eigen::Map<const Eigen::VectorXd>(y + dof, dof),
             qdd = Eigen::Map<const Eigen::VectorXd>(ydot.data() + dof, dof);
  const Mat6N J = jacobian(plant.model(), pdata, q);
  const Vec6 jdqd = jdot_qdot(plant.model(), pdata, q, qd);
  const Vec3 Xd = p.R_K.transpose() * (J.topRows<3>() * qd);
  const Vec3 Xdd = p.R_K.transpose() * (J.topRows<3>() * qdd + jdqd.head<3>());
  double V_dot = 0;
  for (int j = 0; j < 3; ++j) {
    const bool on = p.force_axis[static_cast<size_t>(j)];
    const double Xr_d = on ? p.K_i[j] * s.w[j] : 0.0;
    const double Xr_dd = on ? p.K_i[j] * (s.z[j] - s.w[j]) / p.T[j] : 0.0;
    out.e_dot[j] = Xr_d - Xd[j];
    out.e_ddot[j] = Xr_dd - Xdd[j];
    if (!on) continue;
    const double fdot = (fm[j] - s.f[j]) / p.T_f, fddot = (fmd[j] - fdot) / p.T_f;
    const double hdot =
        -p.T_s[j] * fddot + (f_d_dot[j] - fdot) - p.K_s[j] * (s.z[j] - s.w[j]) / p.T[j];
    V_dot += s.h[j] * hdot;
  }
  out.V_dot = V_dot;
  return out;
}

}  // namespace

ControllerInput ideal_input(Plant& plant, const double* y) {
  const int n = plant.dof();
  ControllerInput in;
  in.q = Eigen::Map<const Eigen::VectorXd>(y, n);
  in.qd = Eigen::Map<const Eigen::VectorXd>(y + n, n);
  in.force_sample = true;
  in.force_S = plant.sensor(y).force_S;
  return in;
}

TrajectoryRow plant_row(double t, Plant& plant, const double* y, const VecN& q, const VecN& qd,
                        const VecN& tau) {
  TrajectoryRow r{};
  plant_row_into(r, t, plant, y, q, qd, tau);
  return r;
}

void plant_row_into(TrajectoryRow& r, double t, Plant& plant, const double* y, const VecN& q,
                    const VecN& qd, const VecN& tau) {
  r.t = t;
  r.q = q;
  r.qd = qd;
  r.tau = tau;
  r.p_tool = plant.contact_point(y);
  r.f_true = plant.task_frame().transpose() * plant.contact_force(y);
  r.contact = plant.in_contact();
}

// ---------------------------------------------------------------------------------------------
// The sampled plant

struct SampledPlant::Impl {
  explicit Impl(const Case& c)
      : servo_model(servo_description(c)),
        plant(plant_description(c), plant_params(c), &servo_model),
        params(controller_params(c)) {}
  RobotDescription servo_model;  ///< the joint servo's model of the arm (joint_position)
  Plant plant;
  ControllerParams params;
  // The servo's set-points in flight: a ring of delay + 1 entries (q_d rad, q'_d rad/s), the one
  // sent at tick k applied from tick k + delay; before the first, the start pose at rest.
  std::vector<VecN> q_ring, qd_ring;
  long sent = 0;
  JacobianCache jac;
  // The integrator: an explicit Runge-Kutta pair (rk) until the plant proves stiff (auto) or
  // throughout (bs3, dopri5); CVODE's BDF (cv) from the start (bdf) or from the hand-over on.
  std::unique_ptr<ExplicitRk> rk;
  std::unique_ptr<Cvode> cv;
  bool auto_switch = false;
  const char* rk_method = "bs3";  ///< the explicit method's name in the counters
  // The automatic choice: steps per tick over a window of ticks; the plant's spectral radius is
  // checked when the explicit method needs more than a few (it then decides).
  long window_ticks = 0, window_steps = 0, steps_seen = 0;
  bool check_now = false;     ///< contact was made in this tick
  VecN tau_integrated, dtau;  ///< the torque of the last tick, and its change (N m)
  Eigen::VectorXd k1;         ///< the first stage after a torque change
  Eigen::VectorXd atol, f0;
  double rtol = 1e-6;
  double switched_at = std::nan("");
  double* state() { return rk ? rk->y() : cv->y(); }
  double max_step = 0;
  void start_bdf(const Eigen::VectorXd& y0) {
    cv = std::make_unique<Cvode>(&plant, rhs_cb, root_cb, Plant::kNumRoots, y0, atol, rtol, jac_cb);
    if (max_step > 0) CVodeSetMaxStep(cv->mem(), max_step);
  }
  std::unique_ptr<SensorChain> chain;
  ControllerInput in;
  CvodeCounters counters;
  double t = 0.0, h_last = 0.0, TP = 0.0, enc = 0.0;
  int n = 0;
  long sensor_saturated = 0;
};

SampledPlant::SampledPlant(const Case& c) : m_(std::make_unique<Impl>(c)) {
  Impl& m = *m_;
  Plant& plant = m.plant;
  const int n = plant.dof();
  m.n = n;
  m.TP = m.params.T_P();
  const SensorChainParams chain = sensor_chain_params(c, m.TP * m.params.sample_every);
  const VecN q_guess = start_seed(c, plant.model().description());
  const Eigen::VectorXd y0 = c.simulate.start == "approach"
                                 ? plant.approach_state(c.simulate.approach_height_m, q_guess)
                                 : plant.equilibrium_state(m.params.f_initial.z(), q_guess);
  Eigen::VectorXd atol(plant.state_size());
  atol.head(n).setConstant(c.simulate.atol_q_rad);
  atol.segment(n, n).setConstant(c.simulate.atol_qd_rad_s);
  int k0 = 2 * n;
  if (plant.compliant()) {
    atol.segment(k0, 3).setConstant(c.simulate.atol_deflection_m);
    atol.segment(k0 + 3, 3).setConstant(c.simulate.atol_deflection_m * 1e3);
    k0 += 6;
  }
  if (plant.analog_filter()) atol.segment(k0, 3).setConstant(c.simulate.atol_force_N);
  m.jac.J.setZero(plant.state_size(), plant.state_size());
  m.jac.eig = Eigen::EigenSolver<Eigen::MatrixXd>(plant.state_size());
  m.f0.setZero(plant.state_size());
  m.k1.setZero(plant.state_size());
  m.tau_integrated = m.dtau = VecN::Zero(n);
  m.jac.y.setZero(plant.state_size());
  m.jac.f1.setZero(plant.state_size());
  m.jac.scale = atol * 1e4;  // typical magnitudes for the finite-difference increments
  plant.jacobian_cache = &m.jac;
  m.atol = atol;
  m.rtol = c.simulate.rtol;
  m.max_step = c.simulate.max_step_s;
  m.chain = std::make_unique<SensorChain>(chain);
  m.enc = c.measurement.encoder_resolution_rad;
  m.in.q = VecN::Zero(n);
  m.in.qd = VecN::Zero(n);
  if (plant.servo()) {
    const size_t slots = static_cast<size_t>(plant_params(c).servo.delay_ticks) + 1;
    m.q_ring.assign(slots, VecN(y0.head(n)));
    m.qd_ring.assign(slots, VecN::Zero(n));
    plant.set_setpoint(m.q_ring[0], m.qd_ring[0], 0.0);
  }
  // auto: a plant already stiff at the start (an absurdly stiff contact) begins with BDF.
  if (c.simulate.integrator == "bdf" ||
      (c.simulate.integrator == "auto" && stiff_at(plant, m.jac, 0.0, y0.data(), m.f0, m.TP))) {
    m.start_bdf(y0);
  } else {
    m.rk_method = c.simulate.integrator == "dopri5" ? "dopri5" : "bs3";
    m.rk = std::make_unique<ExplicitRk>(
        y0, atol, c.simulate.rtol, Plant::kNumRoots, erk_rhs, erk_roots, &plant, kMaxStepsPerCall,
        c.simulate.integrator == "dopri5" ? ExplicitRk::Method::kDormandPrince
                                          : ExplicitRk::Method::kBogackiShampine);
    m.auto_switch = c.simulate.integrator == "auto";
    m.rk->set_max_step(c.simulate.max_step_s);
  }
}

SampledPlant::~SampledPlant() {
  m_->plant.jacobian_cache = nullptr;
}

const ControllerInput& SampledPlant::measure(long k, bool& saturated) {
  Impl& m = *m_;
  const double* y = m.state();
  for (int i = 0; i < m.n; ++i) {
    m.in.q[i] = m.enc > 0 ? m.enc * std::round(y[i] / m.enc) : y[i];
    m.in.qd[i] = y[m.n + i];
  }
  m.in.force_sample = k % m.params.sample_every == 0;
  saturated = false;
  if (m.in.force_sample) {
    // The tool acceleration for inertia compensation is the derivative at t_k under the torque
    // held up to t_k: the explicit method's last (FSAL) stage, or CVODE's dense output; the first
    // sample (and one after a moved surface) evaluates the RHS.
    const double* yd = k == 0 ? nullptr
                       : m.rk ? m.rk->end_derivative()
                              : m.cv->derivative(static_cast<double>(k) * m.TP);
    m.in.force_S =
        m.chain->sample((yd ? m.plant.sensor(y, yd) : m.plant.sensor(y)).force_S, saturated);
    if (saturated) ++m.sensor_saturated;
  }
  return m.in;
}

void SampledPlant::apply(const VecN& tau) {
  if (m_->plant.servo())
    throw InputError(
        "this arm takes joint set-points (robot.interface = \"joint_position\"), not torques");
  m_->plant.set_torque(tau);
}

void SampledPlant::apply_setpoint(const VecN& q_d, const VecN& qd_d) {
  Impl& m = *m_;
  if (!m.plant.servo())
    throw InputError("this arm takes joint torques (robot.interface = \"torque\"), not set-points");
  // Tick k writes slot k mod (delay + 1); the slot after it holds the set-point of tick
  // k - delay, or the start pose while fewer than delay have been sent.
  const long slots = static_cast<long>(m.q_ring.size());
  const size_t in = static_cast<size_t>(m.sent % slots);
  const size_t out = static_cast<size_t>((m.sent + 1) % slots);
  m.q_ring[in] = q_d;  // fixed-capacity vectors: no allocation
  m.qd_ring[in] = qd_d;
  ++m.sent;
  m.plant.set_setpoint(m.q_ring[out], m.qd_ring[out], m.t);
}

void SampledPlant::apply(const HybridController& controller) {
  if (controller.joint_position())
    apply_setpoint(controller.q_setpoint(), controller.qd_setpoint());
  else
    apply(controller.torque());
}

namespace {
constexpr long kMaxEventsPerTick = 200;
}  // namespace

namespace {

/// Adds the explicit integrator's work to c.
void add_rk_counters(CvodeCounters& c, const ExplicitRk& rk) {
  c.steps += rk.counters().steps;
  c.rhs_evals += rk.counters().rhs_evals;
  c.rejected += rk.counters().rejected;
}

/// The contact mode change at a root of Plant's root function (direction dir): contact is made
/// only when penetration grows and left only when the force falls. Returns true if it changed.
bool contact_event(Plant& plant, int dir, const double* y, double t, long& events) {
  const bool on = plant.in_contact();
  bool changed = false;
  if (!on && dir > 0) {
    plant.set_contact(true, Eigen::Map<const Eigen::VectorXd>(y, plant.state_size()));
    changed = true;
  }
  if (on && dir < 0) {
    plant.set_contact(false, Eigen::Map<const Eigen::VectorXd>(y, plant.state_size()));
    changed = true;
  }
  // Contact that makes and breaks without end inside one period (a Zeno bounce of absurd
  // gains or stiffness) would never reach the next tick.
  if (++events > kMaxEventsPerTick)
    throw RuntimeFailure(fmt::format(
        "integrator stopped at t = {:.6f} s: more than {} contact events within one position "
        "period (the tool bounces on the surface without end; gains or stiffness far outside "
        "what this loop can follow)",
        t, kMaxEventsPerTick));
  return changed;
}

}  // namespace

void SampledPlant::advance(long k) {
  Impl& m = *m_;
  const double tk1 = static_cast<double>(k + 1) * m.TP;
  if (m.rk) {
    advance_rk(tk1);
    if (m.auto_switch && stiff_plant()) {
      const Eigen::VectorXd y = Eigen::Map<const Eigen::VectorXd>(m.rk->y(), m.plant.state_size());
      add_rk_counters(m.counters, *m.rk);
      m.h_last = m.rk->last_step();  // BDF's first step: the explicit method's last one
      m.rk.reset();
      m.start_bdf(y);
      m.switched_at = m.t;
    }
    return;
  }
  advance_bdf(k, tk1);
}

bool SampledPlant::stiff_plant() {
  // Bogacki-Shampine takes one step (3 to 4 right-hand sides) per tick on every shipped case
  // (rho(J) T_P at most 2.0). Past rho(J) T_P ~ 2.5, its real stability boundary, a step of T_P
  // is unstable: the step control then cuts and rejects steps near that boundary, where the
  // error estimate is no longer trustworthy (a 5e7 N/m contact wandered by 6 N), so BDF takes
  // over there. Checked at the start, at each contact make, and when a window of 20 ticks
  // averaged more than 2.5 steps (accepted or rejected) per tick; a plant that is merely
  // accuracy-limited (tight rtol) stays explicit.
  Impl& m = *m_;
  constexpr long kWindow = 20;
  const long steps = m.rk->counters().steps + m.rk->counters().rejected;
  m.window_steps += steps - m.steps_seen;
  m.steps_seen = steps;
  const bool contact_made = m.check_now;
  m.check_now = false;
  if (contact_made) {
    m.window_ticks = m.window_steps = 0;  // a new window from the contact on
    return stiff_at(m.plant, m.jac, m.t, m.rk->y(), m.f0, m.TP);
  }
  if (++m.window_ticks < kWindow) return false;
  const bool busy = m.window_steps > 5 * kWindow / 2;
  m.window_ticks = m.window_steps = 0;
  if (!busy) return false;
  return stiff_at(m.plant, m.jac, m.t, m.rk->y(), m.f0, m.TP);
}

const double* SampledPlant::derivative_under_new_torque() {
  Impl& m = *m_;
  if (!m.rk || m.plant.servo()) return nullptr;
  const double* k_end = m.rk->end_derivative();
  if (!k_end) return nullptr;
  m.dtau = m.plant.held_torque() - m.tau_integrated;
  return m.plant.derivative_after_torque_change(m.rk->y(), k_end, m.dtau, m.k1.data()) ? m.k1.data()
                                                                                       : nullptr;
}

void SampledPlant::advance_rk(double tk1) {
  Impl& m = *m_;
  ExplicitRk& rk = *m.rk;
  // The new torque moves only q'' (by D^-1 dtau) where nothing else depends on it: the first
  // stage from the last one without a right-hand side.
  if (const double* k1 = derivative_under_new_torque()) rk.provide_first_stage(k1);
  m.tau_integrated = m.plant.held_torque();
  long events = 0;
  ++m.counters.reinits;
  int dir[Plant::kNumRoots];
  try {
    while (rk.advance(m.t, tk1, dir) == ExplicitRk::Stop::kRoot) {
      ++m.counters.events;
      const bool was = m.plant.in_contact();
      contact_event(m.plant, dir[0], rk.y(), m.t, events);
      // Contact is where stiffness appears: auto checks at the end of this tick.
      if (!was && m.plant.in_contact()) m.check_now = true;
    }
  } catch (const RuntimeFailure& e) {
    throw RuntimeFailure(
        fmt::format("{} (state: {})", e.what(), state_text(rk.y(), m.plant.state_size())));
  }
}

void SampledPlant::advance_bdf(long k, double tk1) {
  Impl& m = *m_;
  Plant& plant = m.plant;
  Cvode& cv = *m.cv;
  CvodeCounters& cc = m.counters;
  double& t = m.t;
  // Integrate the held torque to the next tick, restarting at every contact event.
  m.jac.tick = k;
  m.jac.calls_this_tick = 0;
  cv.reinit(t, cc);
  // Start from the last step size: skips CVODE's initial-step estimate (extra RHS calls).
  if (m.h_last > 0) CVodeSetInitStep(cv.mem(), std::min(m.h_last, tk1 - t));
  CVodeSetStopTime(cv.mem(), tk1);
  long events = 0;
  for (;;) {
    if (tk1 - t <= 4 * 2.2e-16 * std::max(std::abs(t), std::abs(tk1))) {
      t = tk1;
      break;
    }
    const int flag = CVode(cv.mem(), tk1, cv.vec(), &t, CV_NORMAL);
    if (flag == CV_ROOT_RETURN) {
      int dir[Plant::kNumRoots];
      CVodeGetRootInfo(cv.mem(), dir);
      ++cc.events;
      contact_event(plant, dir[0], cv.y(), t, events);
      m.jac.valid = false;  // the contact mode changed the right-hand side
      cv.reinit(t, cc);
      CVodeSetStopTime(cv.mem(), tk1);
      continue;
    }
    if (flag >= 0) CVodeGetLastStep(cv.mem(), &m.h_last);
    if (flag < 0)
      throw RuntimeFailure(fmt::format("integrator failed at t = {:.6f} s: {} (state: {})", t,
                                       CVodeGetReturnFlagName(flag),
                                       state_text(cv.y(), plant.state_size())));
    break;
  }
}

void SampledPlant::move_surface(double d_m) {
  Impl& m = *m_;
  m.plant.move_surface(d_m);
  double g[Plant::kNumRoots];
  m.plant.roots(m.state(), g);
  const Eigen::Map<const Eigen::VectorXd> y(m.state(), m.plant.state_size());
  if (m.plant.in_contact() && g[0] < 0) m.plant.set_contact(false, y);
  if (!m.plant.in_contact() && g[0] > 0) m.plant.set_contact(true, y);
  m.jac.valid = false;
  if (m.rk) m.rk->touch();  // the derivative at the end of the last step no longer holds
}

bool SampledPlant::joint_position() const {
  return m_->plant.servo();
}

VecN SampledPlant::applied_torque() {
  Impl& m = *m_;
  if (!m.plant.servo()) return m.plant.held_torque();
  return m.plant.servo_torque(m.t, m.state());
}

Plant& SampledPlant::plant() {
  return m_->plant;
}
const double* SampledPlant::y() const {
  return m_->state();
}
double SampledPlant::t() const {
  return m_->t;
}
const ControllerParams& SampledPlant::params() const {
  return m_->params;
}
long SampledPlant::sensor_saturated_samples() const {
  return m_->sensor_saturated;
}

CvodeCounters SampledPlant::counters() {
  Impl& m = *m_;
  CvodeCounters cc = m.counters;
  if (m.rk) {
    add_rk_counters(cc, *m.rk);
    cc.method = m.rk_method;
    return cc;
  }
  m.cv->harvest(cc);
  cc.jac_evals = m.jac.fresh;  // Jacobians actually computed (CVODE counts reuses of the cache)
  cc.rhs_evals += m.jac.fresh * m.plant.state_size();
  cc.method = std::isnan(m.switched_at) ? "bdf" : "bs3+bdf";
  cc.switched_at_s = m.switched_at;
  return cc;
}

void check_runnable(const Case& c) {
  if (c.simulate.mode == "continuous") {
    Case short_run = c;
    short_run.simulate.duration_s = controller_params(c).T_P();
    (void)simulate_continuous(short_run);
    return;
  }
  SampledPlant sp(c);
  const RobotModel nominal(nominal_description(c));
  const HybridController controller(nominal, sp.params());
}

SimulationResult simulate(const Case& c) {
  if (c.simulate.mode == "continuous") return simulate_continuous(c);
  const auto wall0 = std::chrono::steady_clock::now();
  SampledPlant sp(c);
  Plant& plant = sp.plant();
  const RobotModel nominal(nominal_description(c));
  const ControllerParams& params = sp.params();
  HybridController controller(nominal, params);
  const double TP = params.T_P();
  long out_every = 1;
  if (c.simulate.output_period_s > 0)
    out_every = whole_multiple(c.simulate.output_period_s, TP, "simulate.output_period_s", c,
                               "controller.position_period_s", 1, kMaxTicks);
  Summary summary;
  SimulationResult result;
  const long K = simulated_ticks(c, TP, out_every);
  result.rows.reserve(static_cast<size_t>(K / out_every + 2));

  UpdateAnalysis update;
  long saturated_ticks = 0, dls_ticks = 0;  // counted here, from the controller's snapshots
  RobotData pdata(plant.model());
  Eigen::VectorXd ydot_buf(plant.state_size());
  for (long k = 0; k <= K; ++k) {
    const double tk = static_cast<double>(k) * TP;
    bool sat = false;
    const ControllerInput& in = sp.measure(k, sat);
    if (k == 0) controller.reset(in);
    const double* y = sp.y();
    const VecN& tau = controller.step(in);
    sp.apply(controller);
    if (controller.snapshot().saturated_joints) ++saturated_ticks;
    if (controller.snapshot().dls) ++dls_ticks;
    if (controller.snapshot().force_tick && !controller.snapshot().approach)
      update = analyse_update(plant, pdata, controller, y, tk, sp.derivative_under_new_torque(),
                              ydot_buf);
    if (k % out_every == 0) {
      const ControllerSnapshot& s = controller.snapshot();
      TrajectoryRow& r = result.rows.emplace_back();
      plant_row_into(r, tk, plant, y, in.q, in.qd, tau);
      set_force_loop_columns(r, s);
      r.V = s.V;
      r.dV = s.dV;
      r.V_dot = update.V_dot;
      r.e_dot = update.e_dot;
      r.e_ddot = update.e_ddot;
      r.y = Eigen::Map<const Eigen::VectorXd>(y, plant.state_size());
      r.force_tick = controller.snapshot().force_tick;
      r.dls = s.dls;
      r.tau_saturated = s.saturated_joints;
      r.joint_limit = joints_outside_limits(plant.model().description(), r.q);
      r.posture_error = s.posture_error;
      r.saturated = sat;
    }
    if (k == K) break;
    sp.advance(k);
  }
  const double wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  summary = metrics(c, result.rows);
  summary.cvode = sp.counters();
  summary.sensor_saturated_samples = sp.sensor_saturated_samples();
  summary.torque_saturated_ticks = saturated_ticks;
  summary.dls_ticks = dls_ticks;
  summary.wall_s = wall;
  summary.rtf = c.simulate.duration_s / wall;
  result.summary = summary;
  return result;
}

double spec_band_N(const Case& c, double step_N) {
  return c.spec.band_N > 0 ? c.spec.band_N : c.spec.band_pct / 100.0 * std::abs(step_N);
}

Summary metrics(const Case& c, const std::vector<TrajectoryRow>& rows) {
  Summary s;
  if (rows.size() < 2) return s;
  // The step axis: the axis of the largest change of the desired force over the segments.
  const Vec3 f0 = Vec3(c.reference.initial_N.data());
  Vec3 change = Vec3::Zero(), prev = f0;
  for (const auto& g : c.reference.segment) {
    const Vec3 f1(g.force_N.data());
    change += (f1 - prev).cwiseAbs();
    prev = f1;
  }
  int ax = 2;
  change.maxCoeff(&ax);
  s.step_axis = ax;
  // The noise-free contact force through the case's W_f, sampled at the row period. A robot's
  // log has no true force (NaN): its measured force stands in.
  const bool truth = std::isfinite(rows[0].f_true[ax]);
  auto force = [&](size_t i) { return truth ? rows[i].f_true[ax] : rows[i].f_meas[ax]; };
  const double dt = rows[1].t - rows[0].t;
  const double b = std::exp(-dt / c.measurement.filter_time_constant_s);
  std::vector<double> y(rows.size());
  y[0] = force(0);
  for (size_t i = 1; i < rows.size(); ++i) y[i] = b * y[i - 1] + (1 - b) * force(i);
  const double t_end = rows.back().t;
  // Steady window: the last spec.window_s of the run (at least two rows).
  size_t tail = rows.size() - 2;
  while (tail > 0 && rows[tail - 1].t >= t_end - c.spec.window_s) --tail;
  double mean_err = 0, lo = kInf, hi = -kInf, mean_f = 0;
  for (size_t i = tail; i < rows.size(); ++i) {
    const double e = force(i) - rows[i].f_d[ax];
    mean_err += e, mean_f += force(i);
    lo = std::min(lo, e), hi = std::max(hi, e);
  }
  const double nt = static_cast<double>(rows.size() - tail);
  s.final_force_N = mean_f / nt;
  s.steady_state_error_N = -mean_err / nt;
  s.steady_ripple_pp_N = hi - lo;
  s.final_error_N = std::abs(rows.back().f_d[ax] - y.back());
  for (const auto& r : rows) {
    if (r.tau_saturated) ++s.torque_saturated_ticks;
    if (r.joint_limit) ++s.joint_limit_rows;
    s.posture_error_max_rad = std::max(s.posture_error_max_rad, r.posture_error);
  }
  bool touched = false;
  for (const auto& r : rows) {
    touched = touched || r.contact;
    if (touched && !r.contact) ++s.contact_lost_rows;
  }
  // Each segment is a step analysed from the end of its ramp to the next segment's start (the
  // last one to the end of the run); a last exit within the final 10% of that window is not
  // evidence of settling.
  Vec3 from = f0;
  bool all_settled = !c.reference.segment.empty();
  double worst_ts = 0;
  for (size_t g = 0; g < c.reference.segment.size(); ++g) {
    const ReferenceSegment& seg = c.reference.segment[g];
    const Vec3 to(seg.force_N.data());
    const double delta = to[ax] - from[ax], yf = to[ax];
    from = to;
    const double t_step = seg.start_s + seg.ramp_s;
    const double t_win =
        g + 1 < c.reference.segment.size() ? c.reference.segment[g + 1].start_s : t_end + dt;
    const double band = spec_band_N(c, delta);
    if (g == 0) s.band_N = band;
    if (delta != 0) s.steady_band_N = band;
    if (delta == 0) {
      s.step_settling_s.push_back(0.0);
      s.step_overshoot_pct.push_back(0.0);
      continue;
    }
    double peak = 0;
    long last_out = -1;
    size_t first = rows.size(), last = 0;
    for (size_t i = 0; i < rows.size(); ++i) {
      if (rows[i].t < t_step || rows[i].t >= t_win) continue;
      first = std::min(first, i);
      last = i;
      const double err = std::abs(y[i] - yf);
      peak = std::max(peak, std::copysign(1.0, delta) * (y[i] - yf));
      if (err > band) last_out = static_cast<long>(i);
      if (i > first && g == 0)  // trapezoidal rule
        s.band_excess_s +=
            0.5 * (rows[i].t - rows[i - 1].t) *
            (std::max(0.0, err / std::abs(delta) - band / std::abs(delta)) +
             std::max(0.0, std::abs(y[i - 1] - yf) / std::abs(delta) - band / std::abs(delta)));
    }
    s.step_overshoot_pct.push_back(100.0 * std::max(0.0, peak) / std::abs(delta));
    s.overshoot_pct = std::max(s.overshoot_pct, s.step_overshoot_pct.back());
    std::optional<double> settled;
    if (first >= rows.size()) {
      settled.reset();  // the run ends before this step
    } else if (last_out < 0) {
      settled = 0.0;
    } else if (static_cast<size_t>(last_out) < last) {
      const size_t i = static_cast<size_t>(last_out);
      const double e0 = std::abs(y[i] - yf), e1 = std::abs(y[i + 1] - yf);
      const double ts = rows[i].t + (e0 - band) / (e0 - e1) * (rows[i + 1].t - rows[i].t);
      const double t_last = rows[last].t;
      if (ts < t_last - 0.1 * (t_last - t_step)) settled = ts - t_step;
    }
    s.step_settling_s.push_back(settled);
    if (settled)
      worst_ts = std::max(worst_ts, *settled);
    else
      all_settled = false;
    if (g == 0) {
      // Reaching: h leaves the band when the step reaches the force loop; the reaching time is
      // when it first comes back (0 if it never leaves). Then the quasi-sliding band: the
      // largest |h| at force ticks after reaching, within this step's window.
      bool left = false;
      for (size_t i = 0; i < rows.size(); ++i) {
        if (rows[i].t < seg.start_s || rows[i].t >= t_win) continue;
        const bool inside = std::abs(rows[i].h[ax]) <= band;
        if (!inside) left = true;
        if (left && inside && !s.reaching_time_s) s.reaching_time_s = rows[i].t - seg.start_s;
        if (s.reaching_time_s && rows[i].force_tick)
          s.sliding_band_N = std::max(s.sliding_band_N, std::abs(rows[i].h[ax]));
      }
      if (!left) s.reaching_time_s = 0.0;
    }
  }
  if (all_settled) s.settling_time_s = worst_ts;
  return s;
}

std::string trajectory_csv_header(int joints) {
  std::string out = "t_s";
  for (int i = 1; i <= joints; ++i) out += fmt::format(",q{}_rad", i);
  for (int i = 1; i <= joints; ++i) out += fmt::format(",qd{}_rad_s", i);
  for (int i = 1; i <= joints; ++i) out += fmt::format(",tau{}_N_m", i);
  for (const char* a : {"x", "y", "z"}) out += fmt::format(",tool_{}_m", a);
  for (const char* sig : {"f_true", "f_meas", "f_filt", "f_d", "h", "z", "w"})
    for (const char* a : {"x", "y", "z"}) out += fmt::format(",{}_{}_N", sig, a);
  for (const char* a : {"x", "y", "z"}) out += fmt::format(",X_f_{}_m", a);
  out += ",V_N2,dV_N2,V_dot_N2_s,contact,sensor_saturated,dls,tau_saturated_joints";
  out += ",joint_limit_joints";
  out += ",posture_error_rad";
  return out;
}

void append_trajectory_row(std::string& out, const TrajectoryRow& r) {
  // Shortest representation that reads back to the same double: logs replay exactly. Compiled
  // formats straight into `out`: no temporary string per value.
  auto it = std::back_inserter(out);
  fmt::format_to(it, FMT_COMPILE("{}"), r.t);
  auto add = [&](const auto& v) {
    for (int i = 0; i < v.size(); ++i) fmt::format_to(it, FMT_COMPILE(",{}"), v[i]);
  };
  add(r.q), add(r.qd), add(r.tau), add(r.p_tool), add(r.f_true), add(r.f_meas), add(r.f_filt);
  add(r.f_d), add(r.h), add(r.z), add(r.w), add(r.X_f);
  fmt::format_to(it, FMT_COMPILE(",{},{},{},{},{},{},{},{},{}"), r.V, r.dV, r.V_dot,
                 r.contact ? 1 : 0, r.saturated ? 1 : 0, r.dls ? 1 : 0, r.tau_saturated,
                 r.joint_limit, r.posture_error);
}

void write_trajectory_csv(const std::string& path, const std::vector<TrajectoryRow>& rows) {
  const int n = rows.empty() ? 6 : static_cast<int>(rows.front().q.size());
  std::string out = trajectory_csv_header(n) + "\n";
  out.reserve(out.size() +
              rows.size() * 24 * static_cast<size_t>(3 * n + 36));  // ~24 chars a value
  for (const auto& r : rows) {
    append_trajectory_row(out, r);
    out += '\n';
  }
  write_file_atomic(path, out);
}

std::string summary_json(const Summary& s) {
  nlohmann::json j;
  j["settling_time_s"] = s.settling_time_s ? nlohmann::json(*s.settling_time_s) : nlohmann::json();
  j["overshoot_pct"] = s.overshoot_pct;
  j["steady_state_error_N"] = s.steady_state_error_N;
  j["steady_ripple_pp_N"] = s.steady_ripple_pp_N;
  j["sliding_band_N"] = s.sliding_band_N;
  j["final_error_N"] = s.final_error_N;
  j["contact_lost_rows"] = s.contact_lost_rows;
  j["joint_limit_rows"] = s.joint_limit_rows;
  j["posture_error_max_rad"] = s.posture_error_max_rad;
  j["torque_saturated_ticks"] = s.torque_saturated_ticks;
  j["reaching_time_s"] = s.reaching_time_s ? nlohmann::json(*s.reaching_time_s) : nlohmann::json();
  j["final_force_N"] = s.final_force_N;
  j["rtf"] = s.rtf;
  j["integrator"] = {
      {"method", s.cvode.method},
      {"switched_at_s", std::isnan(s.cvode.switched_at_s) ? nlohmann::json()
                                                          : nlohmann::json(s.cvode.switched_at_s)},
      {"steps", s.cvode.steps},
      {"rejected_steps", s.cvode.rejected},
      {"rhs_evals", s.cvode.rhs_evals},
      {"jac_evals", s.cvode.jac_evals},
      {"reinits", s.cvode.reinits},
      {"events", s.cvode.events}};
  return j.dump(2) + "\n";
}

}  // namespace vsfc
