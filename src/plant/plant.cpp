#include "vsfc/plant/plant.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "vsfc/dynamics/cholesky.hpp"
#include "vsfc/plant/start_pose.hpp"
#include "vsfc/util/errors.hpp"

namespace vsfc {

namespace {

/// sign(d) |d|^n, the smooth extension of d^n through d = 0 for the RHS.
double signed_pow(double d, double n) {
  return std::copysign(std::pow(std::abs(d), n), d);
}

}  // namespace

Eigen::Matrix3d task_frame_from_normal(const Eigen::Vector3d& surface_normal) {
  const Eigen::Vector3d z = -surface_normal.stableNormalized();
  Eigen::Vector3d x = Eigen::Vector3d::UnitX() - z.x() * z;
  if (x.norm() < 1e-6) x = Eigen::Vector3d::UnitY() - z.y() * z;
  x.normalize();
  Eigen::Matrix3d R;
  R.col(0) = x;
  R.col(1) = z.cross(x);
  R.col(2) = z;
  return R;
}

void add_point_mass_at_tool(RobotDescription& d, double mass_kg, const Eigen::Matrix3d& I_tool) {
  if (mass_kg <= 0 && I_tool.isZero()) return;
  LinkInertia& L = d.joints.back().link;
  const Eigen::Vector3d p = d.tool.translation();  // tool point in the last link frame
  const double m = L.mass_kg + mass_kg;
  const Eigen::Vector3d c = m > 0 ? Eigen::Vector3d((L.mass_kg * L.com_m + mass_kg * p) / m) : p;
  const Eigen::Matrix3d R = d.tool.linear();  // tool axes in the last link frame
  L.inertia_kg_m2 = L.inertia_kg_m2 + parallel_axis(L.mass_kg, L.com_m - c) +
                    parallel_axis(mass_kg, p - c) + R * I_tool * R.transpose();
  L.com_m = c;
  L.mass_kg = m;
}

bool inverse_kinematics(const RobotModel& model, RobotData& data, const Eigen::Vector3d& p,
                        const Eigen::Matrix3d& R, VecN& q) {
  const int n = model.dof();
  for (int it = 0; it < 200; ++it) {
    const Mat6N& J = jacobian(model, data, q, Frame::kBase);
    Vec6 e;
    e.head<3>() = p - data.T_tool.translation();
    e.tail<3>() = rotation_vector(R * data.T_tool.linear().transpose());
    if (e.head<3>().norm() < 1e-10 && e.tail<3>().norm() < 1e-10) return true;
    const double lambda = 1e-3;
    const Eigen::Matrix<double, 6, 6> A =
        J * J.transpose() + lambda * lambda * Eigen::Matrix<double, 6, 6>::Identity();
    const VecN dq = J.transpose() * A.ldlt().solve(e);
    q.head(n) += dq;
  }
  return false;
}

double ContactParams::penetration_at(double force_N) const {
  return normal == Normal::kLinear ? force_N / stiffness_N_per_m
                                   : std::pow(force_N / stiffness_N_per_m, 1.0 / hc_exponent);
}

void PlantParams::validate() const {
  if (tool.sensor == ToolSensorParams::Sensor::kCompliant && tool.tool_mass_kg <= 0)
    throw InputError(
        fmt::format("{}: tool.mass_kg = {} must be > 0 with tool.sensor = \"compliant\"",
                    origins.where("tool.mass_kg"), tool.tool_mass_kg));
  const double norm = contact.surface_normal_W.stableNorm();
  if (!(norm > 0) || !std::isfinite(norm))
    throw InputError(fmt::format("{}: environment.surface_normal must be finite and not zero",
                                 origins.where("environment.surface_normal")));
}

Plant::Plant(const RobotDescription& robot, const PlantParams& p,
             const RobotDescription* servo_model)
    : p_(p) {
  model_ = std::make_unique<RobotModel>(robot);
  data_ = std::make_unique<RobotData>(*model_);
  n_ = model_->dof();
  compliant_ = p.tool.sensor == ToolSensorParams::Sensor::kCompliant;
  analog_ = p.tool.analog_filter;
  nx_ = 2 * n_ + (compliant_ ? 6 : 0) + (analog_ ? 3 : 0);
  p.validate();
  n_W_ = p.contact.surface_normal_W.stableNormalized();
  p_e_ = p.contact.surface_point_W_m;
  R_K_ = task_frame_from_normal(n_W_);
  tau_ = VecN::Zero(n_);
  q_ = VecN::Zero(n_);
  qd_ = VecN::Zero(n_);
  rhs_q_ = rhs_qd_ = dqdd_ = VecN::Zero(n_);
  servo_on_ = p.servo.enabled;
  if (servo_on_) {
    if (!servo_model || static_cast<int>(servo_model->joints.size()) != n_)
      throw InputError("the joint servo needs its model of the arm, with the arm's joints");
    if (!(p.servo.omega_rad_s > 0) || !std::isfinite(p.servo.omega_rad_s) || !(p.servo.zeta > 0))
      throw InputError(
          fmt::format("the joint servo's bandwidth {} rad/s and damping {} must be > 0",
                      p.servo.omega_rad_s, p.servo.zeta));
    servo_model_ = std::make_unique<RobotModel>(*servo_model);
    servo_data_ = std::make_unique<RobotData>(*servo_model_);
    sq_ = VecN::Zero(n_);
    sqd_ = VecN::Zero(n_);
    sacc_ = VecN::Zero(n_);
    stau_ = VecN::Zero(n_);
    tau_max_ = VecN::Zero(n_);
    for (int i = 0; i < n_; ++i) tau_max_[i] = robot.joints[static_cast<size_t>(i)].tau_max_N_m;
  }
}

const VecN& Plant::servo_torque(double t, const double* y) {
  for (int i = 0; i < n_; ++i) {
    q_[i] = y[i];
    qd_[i] = y[n_ + i];
  }
  const double w = p_.servo.omega_rad_s, w2 = w * w, d = 2.0 * p_.servo.zeta * w, s = t - st0_;
  for (int i = 0; i < n_; ++i)
    sacc_[i] = w2 * (sq_[i] + sqd_[i] * s - q_[i]) + d * (sqd_[i] - qd_[i]);
  // The servo's model knows the arm's inertia, its rotors and gravity; friction and the payload
  // are disturbances its loop rejects only as far as its bandwidth allows.
  DynamicsOptions o = p_.dynamics;
  o.friction = false;
  stau_ = rnea(*servo_model_, *servo_data_, q_, qd_, sacc_, o);
  for (int i = 0; i < n_; ++i) stau_[i] = std::clamp(stau_[i], -tau_max_[i], tau_max_[i]);
  return stau_;
}

Eigen::Vector3d Plant::contact_point(const double* y) {
  for (int i = 0; i < n_; ++i) q_[i] = y[i];
  forward_kinematics(*model_, *data_, q_);
  Eigen::Vector3d x = data_->T_tool.translation();
  if (compliant_) x += Eigen::Vector3d(y[2 * n_], y[2 * n_ + 1], y[2 * n_ + 2]);
  return x;
}

void Plant::set_contact(bool on, const Eigen::Ref<const Eigen::VectorXd>& y) {
  contact_ = on;
  rhs_valid_ = false;
  if (on) anchor_ = contact_point(y.data());
}

void Plant::evaluate(const double* y, Forces& out) {
  for (int i = 0; i < n_; ++i) {
    q_[i] = y[i];
    qd_[i] = y[n_ + i];
  }
  const Mat6N& J = jacobian(*model_, *data_, q_, Frame::kBase);
  Eigen::Vector3d x = data_->T_tool.translation();
  Eigen::Vector3d v = J.topRows<3>() * qd_;
  Eigen::Vector3d d = Eigen::Vector3d::Zero(), dd = Eigen::Vector3d::Zero();
  if (compliant_) {
    d = Eigen::Vector3d(y[2 * n_], y[2 * n_ + 1], y[2 * n_ + 2]);
    dd = Eigen::Vector3d(y[2 * n_ + 3], y[2 * n_ + 4], y[2 * n_ + 5]);
    x += d;
    v += dd;
  }
  const ContactParams& env = p_.contact;
  const double pen = n_W_.dot(p_e_ - x), pen_rate = -n_W_.dot(v);
  double fn;
  if (env.normal == ContactParams::Normal::kLinear)
    fn = env.stiffness_N_per_m * pen + env.damping_N_s_per_m * pen_rate;
  else
    fn = env.stiffness_N_per_m * signed_pow(pen, env.hc_exponent) *
         (1.0 + env.hc_damping_s_per_m * pen_rate);
  out.normal_unclamped = fn;
  out.penetration = pen;
  out.contact.setZero();
  if (contact_) {
    out.contact = fn * n_W_;
    for (int i = 0; i < 2; ++i) {
      const Eigen::Vector3d t = R_K_.col(i);
      double ft = 0.0;
      if (env.tangential == ContactParams::Tangential::kSpringDamper)
        ft = -env.tangential_stiffness_N_per_m[static_cast<size_t>(i)] * t.dot(x - anchor_) -
             env.tangential_damping_N_s_per_m[static_cast<size_t>(i)] * t.dot(v);
      else if (env.tangential == ContactParams::Tangential::kCoulomb)
        ft = -env.friction_coefficient * std::max(fn, 0.0) *
             std::tanh(t.dot(v) / env.friction_smoothing_m_s);
      out.contact += ft * t;
    }
  }
  out.spring =
      compliant_ ? Eigen::Vector3d(-p_.tool.stiffness_N_per_m * d - p_.tool.damping_N_s_per_m * dd)
                 : Eigen::Vector3d::Zero();
}

int Plant::rhs(double t, const double* y, double* ydot) {
  // The servo's torque first: it leaves q_, qd_ at y, and evaluate() sets them again.
  const VecN& tau = servo_on_ ? servo_torque(t, y) : tau_;
  Forces F;
  evaluate(y, F);  // leaves FK, J of the arm in data_
  Vec6 w = Vec6::Zero();
  // The wrench the arm's tool point exerts: on the tool mass (compliant) or on the environment.
  w.head<3>() = compliant_ ? F.spring : Eigen::Vector3d(-F.contact);
  const Mat6N& J = data_->J;  // forward_dynamics() leaves it as evaluate() set it
  rhs_valid_ = false;
  if (!forward_dynamics(*model_, *data_, q_, qd_, tau, p_.dynamics, w, Frame::kBase)) return 1;
  rhs_q_ = q_;  // fixed-capacity vectors: no allocation
  rhs_qd_ = qd_;
  rhs_valid_ = true;
  for (int i = 0; i < n_; ++i) {
    ydot[i] = qd_[i];
    ydot[n_ + i] = data_->qdd[i];
  }
  int k = 2 * n_;
  if (compliant_) {
    const Vec6& jdqd = jdot_qdot(*model_, *data_, q_, qd_);
    const Eigen::Vector3d a_T = J.topRows<3>() * data_->qdd + jdqd.head<3>();
    const Eigen::Vector3d dd(y[k + 3], y[k + 4], y[k + 5]);
    const Eigen::Vector3d ddd =
        (F.spring + F.contact) / p_.tool.tool_mass_kg + model_->gravity() - a_T;
    for (int i = 0; i < 3; ++i) {
      ydot[k + i] = dd[i];
      ydot[k + 3 + i] = ddd[i];
    }
    k += 6;
  }
  if (analog_) {
    const Eigen::Vector3d s = sensor_from(y, F, ydot);  // FK and J are still those of y
    const double Tf = p_.tool.filter_time_constant_s;
    for (int i = 0; i < 3; ++i) ydot[k + i] = (s[i] - y[k + i]) / Tf;
  }
  return 0;
}

bool Plant::derivative_after_torque_change(const double* y, const double* ydot0, const VecN& dtau,
                                           double* ydot) {
  if (servo_on_ || compliant_ || analog_ || !rhs_valid_) return false;
  for (int i = 0; i < n_; ++i)
    if (y[i] != rhs_q_[i] || y[n_ + i] != rhs_qd_[i]) return false;
  dqdd_ = dtau;
  cholesky_solve_in_place(data_->L, dqdd_);
  for (int i = 0; i < n_; ++i) {
    ydot[i] = ydot0[i];
    ydot[n_ + i] = ydot0[n_ + i] + dqdd_[i];
  }
  return true;
}

Eigen::Vector3d Plant::sensor_from(const double* y, const Forces& F, const double* ydot) {
  VecN qdd(n_);
  for (int i = 0; i < n_; ++i) qdd[i] = ydot[n_ + i];
  const Eigen::Vector3d a_T =
      data_->J.topRows<3>() * qdd + jdot_qdot(*model_, *data_, q_, qd_).head<3>();
  const Eigen::Vector3d g = model_->gravity();
  Eigen::Vector3d a_tool = a_T, raw;
  if (compliant_) {
    a_tool += Eigen::Vector3d(ydot[2 * n_ + 3], ydot[2 * n_ + 4], ydot[2 * n_ + 5]);
    raw = F.spring;  // what the sensor spring transmits to the tool
  } else {
    raw = p_.tool.tool_mass_kg * (a_T - g) - F.contact;  // flange on the rigid tool
  }
  (void)y;
  // The preprocessing unit removes the tool's weight and inertia force, so what remains is the
  // force the tool exerts on the environment.
  const ToolSensorParams& mc = p_.tool;
  Eigen::Vector3d comp = raw;
  if (mc.compensate_tool_gravity) comp += p_.tool.tool_mass_kg * g;
  if (mc.compensate_tool_inertia) comp -= p_.tool.tool_mass_kg * a_tool;
  return data_->T_tool.linear().transpose() * comp;
}

void Plant::roots(const double* y, double* g) {
  Forces F;
  evaluate(y, F);
  // Penetration in mm keeps the root function O(1) (SUNDIALS 6.4 underflow in the sign test).
  g[0] = contact_ ? F.normal_unclamped : 1e3 * F.penetration;
}

SensorSignal Plant::sensor(const double* y) {
  if (ydot_scratch_.size() != nx_) ydot_scratch_.resize(nx_);
  rhs(y, ydot_scratch_.data());
  Forces F;
  evaluate(y, F);
  SensorSignal s;
  s.force_S = sensor_from(y, F, ydot_scratch_.data());
  return s;
}

SensorSignal Plant::sensor(const double* y, const double* ydot) {
  Forces F;
  evaluate(y, F);
  SensorSignal s;
  s.force_S = sensor_from(y, F, ydot);
  return s;
}

Eigen::Vector3d Plant::contact_force(const double* y) {
  Forces F;
  evaluate(y, F);
  return -F.contact;
}

Eigen::Vector3d Plant::contact_force_rate(const double* y, const double* ydot) {
  if (!contact_) return Eigen::Vector3d::Zero();
  Forces F;
  evaluate(y, F);  // leaves q_, qd_ and the Jacobian J of y in data_
  VecN u(n_), a(n_);
  for (int i = 0; i < n_; ++i) {
    u[i] = ydot[i];
    a[i] = ydot[n_ + i];
  }
  const auto Jv = data_->J.topRows<3>();
  // The tool point's velocity v = J_v(q) q' and the rates of x and v. The q-derivative of J_v q'
  // in direction u is the position's Hessian p''[u, q'], bilinear: jdot_qdot gives p''[s, s], so
  // u = q' (the trajectory) takes one call, u = 0 none and any other u the polarisation of two.
  Eigen::Vector3d v = Jv * qd_, x_dot = Jv * u, v_dot = Jv * a;
  if (u == qd_) {
    v_dot += jdot_qdot(*model_, *data_, q_, qd_).head<3>();
  } else if (!u.isZero(0.0)) {
    const VecN sum = u + qd_, diff = u - qd_;
    const Eigen::Vector3d hs = jdot_qdot(*model_, *data_, q_, sum).head<3>();
    v_dot += 0.25 * (hs - jdot_qdot(*model_, *data_, q_, diff).head<3>());
  }
  if (compliant_) {
    const int k = 2 * n_;
    v += Eigen::Vector3d(y[k + 3], y[k + 4], y[k + 5]);
    x_dot += Eigen::Vector3d(ydot[k], ydot[k + 1], ydot[k + 2]);
    v_dot += Eigen::Vector3d(ydot[k + 3], ydot[k + 4], ydot[k + 5]);
  }
  const ContactParams& env = p_.contact;
  const double pen = F.penetration, pen_rate = -n_W_.dot(v);
  const double pen_d = -n_W_.dot(x_dot), pen_rate_d = -n_W_.dot(v_dot);
  double fn_d;
  if (env.normal == ContactParams::Normal::kLinear) {
    fn_d = env.stiffness_N_per_m * pen_d + env.damping_N_s_per_m * pen_rate_d;
  } else {
    // d/dpen sign(pen) |pen|^e = e |pen|^(e - 1), e >= 1.
    const double e = env.hc_exponent, c = env.hc_damping_s_per_m;
    fn_d = env.stiffness_N_per_m *
           (e * std::pow(std::abs(pen), e - 1.0) * pen_d * (1.0 + c * pen_rate) +
            signed_pow(pen, e) * c * pen_rate_d);
  }
  Eigen::Vector3d rate = fn_d * n_W_;
  for (int i = 0; i < 2; ++i) {
    const Eigen::Vector3d t = R_K_.col(i);
    double ft_d = 0.0;
    if (env.tangential == ContactParams::Tangential::kSpringDamper) {
      ft_d = -env.tangential_stiffness_N_per_m[static_cast<size_t>(i)] * t.dot(x_dot) -
             env.tangential_damping_N_s_per_m[static_cast<size_t>(i)] * t.dot(v_dot);
    } else if (env.tangential == ContactParams::Tangential::kCoulomb) {
      const double s = env.friction_smoothing_m_s, th = std::tanh(t.dot(v) / s);
      const double fn = F.normal_unclamped;
      ft_d = -env.friction_coefficient *
             ((fn > 0 ? fn_d : 0.0) * th + std::max(fn, 0.0) * (1.0 - th * th) * t.dot(v_dot) / s);
    }
    rate += ft_d * t;
  }
  return -rate;
}

Eigen::VectorXd Plant::approach_state(double height_m, const VecN& q_guess) {
  Eigen::VectorXd y = equilibrium_state(0.0, q_guess);  // on the surface, no force
  // Lift the tool by height_m along the normal (the hanging tool keeps its static offset).
  const Eigen::Vector3d x_tool = p_e_ + height_m * n_W_;
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
  if (compliant_) offset = p_.tool.tool_mass_kg * model_->gravity() / p_.tool.stiffness_N_per_m;
  const VecN q_contact = y.head(n_);
  const PoseSolution sol = solve_start_pose(*model_, *data_, x_tool - offset, R_K_, q_contact);
  if (!sol.ok())
    throw InputError(
        fmt::format("{}: the approach start pose ({} m above the surface) is not reachable: {}",
                    p_.origins.where("simulate.approach_height_m"), format_number(height_m),
                    pose_failure_text(model_->description(), sol)));
  y.head(n_) = sol.q;
  if (compliant_) y.segment<3>(2 * n_) = offset;
  contact_ = false;
  if (analog_) y.tail<3>() = sensor(y.data()).force_S;
  return y;
}

Eigen::VectorXd Plant::equilibrium_state(double force_N, const VecN& q_guess) {
  const ContactParams& env = p_.contact;
  if (force_N < 0)
    throw InputError(fmt::format("{}: reference.initial_N z = {} must be >= 0 to start in contact",
                                 p_.origins.where("reference.initial_N"), force_N));
  const double pen = env.penetration_at(force_N);
  const Eigen::Vector3d x_tool = p_e_ - pen * n_W_;
  const Eigen::Vector3d F_c = force_N * n_W_;  // environment on the tool
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
  if (compliant_)
    offset = (F_c + p_.tool.tool_mass_kg * model_->gravity()) / p_.tool.stiffness_N_per_m;
  // The penetration f / K_e (and the sensor's deflection) place the start pose: name them when
  // they, not the surface point, put it out of reach.
  const Eigen::Vector3d goal = x_tool - offset;
  const double shift = (goal - p_e_).norm();
  if (!goal.allFinite() || shift > 10.0)
    throw InputError(fmt::format(
        "{}: the contact equilibrium of reference.initial_N z = {} N is {} m from the surface "
        "point (penetration f / K_e = {} m with environment.stiffness_N_per_m = {} N/m{}); "
        "allowed: a start pose within reach",
        p_.origins.where("reference.initial_N"), format_number(force_N), format_number(shift),
        format_number(pen), format_number(env.stiffness_N_per_m),
        compliant_ ? fmt::format(", sensor deflection {} m", format_number(offset.norm())) : ""));
  // Within the joint limits: the plain solve's answer when it is in range, else a bounded one.
  const PoseSolution sol = solve_start_pose(*model_, *data_, goal, R_K_, q_guess);
  if (!sol.ok())
    throw InputError(fmt::format(
        "{}: the start pose (tool at [{:.6g}, {:.6g}, {:.6g}] m, z into the surface; penetration "
        "{} m) is not reachable from simulate.q_guess_rad ({}): {}; `vsfc pose CASE` searches "
        "for a start pose within the limits",
        p_.origins.where("environment.surface_point_m"), x_tool.x(), x_tool.y(), x_tool.z(),
        format_number(pen), p_.origins.where("simulate.q_guess_rad"),
        pose_failure_text(model_->description(), sol)));
  const VecN& q = sol.q;
  const double manip = manipulability(jacobian(*model_, *data_, q));
  if (manip < p_.singular_manipulability)
    throw InputError(fmt::format(
        "{}: the start pose is singular (manipulability sqrt(det J J^T) = {:.3g} m^3 < "
        "controller.dls_manipulability = "
        "{:.3g} m^3); move environment.surface_point_m or change simulate.q_guess_rad",
        p_.origins.where("environment.surface_point_m"), manip, p_.singular_manipulability));
  Eigen::VectorXd y = Eigen::VectorXd::Zero(nx_);
  y.head(n_) = q;
  if (compliant_) y.segment<3>(2 * n_) = offset;
  set_contact(true, y);
  if (analog_) {
    const SensorSignal s = sensor(y.data());
    y.tail<3>() = s.force_S;
  }
  return y;
}

}  // namespace vsfc
