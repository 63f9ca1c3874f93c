// Steps vsfc's hybrid position/force controller from a loop of one's own, as a robot bridge or a
// ros2_control plugin would: encoders and a force sample in, joint torques out, once per
// position period. The "robot" here is a PUMA 560 (exact model, no friction) pressing its tool
// point on a flat spring-damper surface below it, integrated by this file with small
// semi-implicit Euler steps. The gains are the paper case's (cases/paper-fig4-sign.toml): sign
// law, force period 10.6 ms, position loop six times faster; 3 N, then a step to 6 N at 2.5 s.
// Exit status 0 only if every printed number is finite, the torques stay bounded and the force
// ends within 2 % of the 6 N asked.
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "vsfc/control/controller.hpp"
#include "vsfc/model/builtin.hpp"

int main() {
  using namespace vsfc;
  const RobotModel robot(puma560_description());  // the controller keeps a reference to it
  RobotData data(robot);

  // The paper's values, per task axis x y z (the task frame: z into the surface).
  ControllerParams p;
  p.T_F = 0.0106;  // s
  p.divider = 6;
  p.law = ControllerParams::Law::kSign;
  p.Kp = Vec6::Constant(400.0);   // 1/s^2, critically damped with Kv
  p.Kv = Vec6::Constant(40.0);    // 1/s
  p.T_s = Vec3::Constant(0.02);   // s, surface time constant
  p.K_s = Vec3::Constant(0.036);  // matching condition (18): K_i (K_e T - D_e)
  p.K_i = Vec3::Constant(3e-5);   // m/(N s)
  p.T = Vec3::Constant(0.025);    // s, second filter (1 / K_v)
  p.u0 = Vec3::Constant(1.0);     // N, switching gain
  p.delta = p.phi = p.k1 = p.k2 = Vec3::Constant(1.0);    // used by the other laws only
  p.R_K = Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();  // surface normal +z: z_K = -z_W
  p.f_initial = Vec3(0.0, 0.0, 3.0);                      // N
  p.segments[0] = {2.5, 0.0, Vec3(0.0, 0.0, 6.0)};        // start s, ramp s, force N
  p.num_segments = 1;
  p.T_f = 0.02;                // s, digital force filter
  p.sample_every = p.divider;  // the sensor is read at the force period
  HybridController controller(robot, p);

  // The plant: the arm at Corke's nominal pose qn, the surface at the tool point's height.
  VecN q = puma_pose("qn"), qd = VecN::Zero(6);
  forward_kinematics(robot, data, q);
  const Vec3 n_W = Vec3::UnitZ();
  const double surface_z = data.T_tool.translation().z();  // m
  const double K_e = 5e4, D_e = 50.0;                      // N/m, N s/m
  DynamicsOptions arm;
  arm.friction = false;
  // Force the tool exerts on the surface (base frame, N) at the state (q, qd); fills data.
  auto contact_W = [&](const VecN& q_, const VecN& qd_) {
    const Mat6N& J = jacobian(robot, data, q_);
    const double pen = surface_z - data.T_tool.translation().z();  // m
    const double pen_rate = -(J.topRows<3>() * qd_).dot(n_W);      // m/s
    return Vec3(-std::max(0.0, K_e * pen + D_e * pen_rate) * n_W);
  };
  auto measure = [&](long tick) {
    ControllerInput in{q, qd, tick % p.sample_every == 0, Vec3::Zero()};
    const Vec3 F_W = contact_W(q, qd);
    in.force_S = data.T_tool.linear().transpose() * F_W;  // sensor frame = tool frame
    return in;
  };

  controller.reset(measure(0));
  const double T_P = p.T_P(), duration_s = 5.0, tau_bound_N_m = 200.0;
  const int substeps = 20;
  double tau_max = 0.0;
  bool finite = true;
  std::printf("%7s %12s %12s %14s %10s\n", "t [s]", "f_d,z [N]", "f_z [N]", "max|tau| [N m]",
              "dls");
  for (long k = 0; k * T_P < duration_s + 1e-9; ++k) {
    const VecN tau = controller.step(measure(k));  // held until the next tick
    const ControllerSnapshot& s = controller.snapshot();
    tau_max = std::max(tau_max, tau.cwiseAbs().maxCoeff());
    finite = finite && tau.allFinite() && s.f.allFinite() && q.allFinite();
    if (k % static_cast<long>(std::lround(0.5 / T_P)) == 0)
      std::printf("%7.3f %12.3f %12.3f %14.3f %10s\n", s.t_s, s.f_d.z(), s.f_m.z(),
                  tau.cwiseAbs().maxCoeff(), s.dls ? "yes" : "no");
    for (int i = 0; i < substeps; ++i) {  // the arm, between two ticks
      Vec6 w = Vec6::Zero();
      w.head<3>() = contact_W(q, qd);
      if (!forward_dynamics(robot, data, q, qd, tau, arm, w, Frame::kBase)) finite = false;
      qd += (T_P / substeps) * data.qdd;
      q += (T_P / substeps) * qd;
    }
  }
  const double f_end = controller.snapshot().f_m.z();
  std::printf("end: f_z = %.3f N (desired 6 N), max |tau| = %.1f N m (bound %.0f N m)\n", f_end,
              tau_max, tau_bound_N_m);
  const bool ok = finite && tau_max < tau_bound_N_m && std::abs(f_end - 6.0) < 0.02 * 6.0;
  std::printf("%s\n",
              ok ? "ok" : "FAILED: non-finite output, torque beyond the bound or force off");
  return ok ? 0 : 1;
}
