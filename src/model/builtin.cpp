#include "vsfc/model/builtin.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <cmath>
#include <numbers>

#include "vsfc/util/errors.hpp"

namespace vsfc {

namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;

struct PumaLink {
  double d, a, alpha;
  double m;
  double rx, ry, rz;
  double Ixx, Iyy, Izz;
  double Jm, G, B, TcPos, TcNeg;
  double qmin_deg, qmax_deg;
};

// Corke's Robotics Toolbox PUMA 560 (see builtin.hpp for the sources).
constexpr PumaLink kPuma560[6] = {
    {0.0, 0.0, kPi / 2, 0.0, 0, 0, 0, 0, 0.35, 0, 200e-6, -62.6111, 1.48e-3, 0.395, -0.435, -160,
     160},
    {0.0, 0.4318, 0.0, 17.4, -0.3638, 0.006, 0.2275, 0.13, 0.524, 0.539, 200e-6, 107.815, 0.817e-3,
     0.126, -0.071, -45, 225},
    {0.15005, 0.0203, -kPi / 2, 4.8, -0.0203, -0.0141, 0.070, 0.066, 0.086, 0.0125, 200e-6,
     -53.7063, 1.38e-3, 0.132, -0.105, -225, 45},
    {0.4318, 0.0, kPi / 2, 0.82, 0, 0.019, 0, 1.8e-3, 1.3e-3, 1.8e-3, 33e-6, 76.0364, 71.2e-6,
     11.2e-3, -16.9e-3, -110, 170},
    {0.0, 0.0, -kPi / 2, 0.34, 0, 0, 0, 0.3e-3, 0.4e-3, 0.3e-3, 33e-6, 71.923, 82.6e-6, 9.26e-3,
     -14.5e-3, -100, 100},
    {0.0, 0.0, 0.0, 0.09, 0, 0, 0.032, 0.15e-3, 0.15e-3, 0.04e-3, 33e-6, 76.686, 36.7e-6, 3.96e-3,
     -10.5e-3, -266, 266},
};

RobotDescription puma_from_table(const PumaLink (&t)[6], double s, double d3, double a2, double a3,
                                 double d4) {
  RobotDescription r;
  const double mass_scale = s * s * s, inertia_scale = std::pow(s, 5),
               torque_scale = std::pow(s, 4);
  for (int i = 0; i < 6; ++i) {
    const PumaLink& L = t[i];
    JointSpec j;
    j.name = fmt::format("joint{}", i + 1);
    DhRow row{L.d, L.a, L.alpha, 0.0};
    if (i == 1) row.a_m = a2;
    if (i == 2) {
      row.d_m = d3;
      row.a_m = a3;
    }
    if (i == 3) row.d_m = d4;
    set_dh_kinematics(j, row, DhConvention::kStandard);
    j.link.mass_kg = L.m * mass_scale;
    j.link.com_m = Eigen::Vector3d(L.rx, L.ry, L.rz) * s;
    j.link.inertia_kg_m2 = Eigen::Vector3d(L.Ixx, L.Iyy, L.Izz).asDiagonal();
    j.link.inertia_kg_m2 *= inertia_scale;
    j.rotor_inertia_kg_m2 = L.Jm * inertia_scale;
    j.gear_ratio = L.G;
    j.viscous_motor_N_m_s_per_rad = L.B * torque_scale;
    j.coulomb_pos_motor_N_m = L.TcPos * torque_scale;
    j.coulomb_neg_motor_N_m = L.TcNeg * torque_scale;
    j.q_min_rad = L.qmin_deg * kDeg;
    j.q_max_rad = L.qmax_deg * kDeg;
    r.joints.push_back(j);
  }
  return r;
}

}  // namespace

RobotDescription puma560_description() {
  RobotDescription r = puma_from_table(kPuma560, 1.0, 0.15005, 0.4318, 0.0203, 0.4318);
  r.name = "puma560";
  r.source =
      "Corke, Robotics Toolbox mdl_puma560 / Puma560.py: Armstrong, Khatib & Burdick 1986; "
      "Corke & Armstrong-Helouvry, ICRA 1994; limits Wang & Chen 1991";
  r.estimated = false;
  return r;
}

RobotDescription puma260_description() {
  constexpr double kInch = 0.0254;
  const double s = 8.0 / 17.0;  // upper arm 8.0 in against the PUMA 560's 0.4318 m = 17.0 in
  RobotDescription r = puma_from_table(kPuma560, s, 5.0 * kInch, 8.0 * kInch, 0.0, 8.0 * kInch);
  r.name = "puma260";
  r.source =
      "ESTIMATE: kinematics from UPenn MEAM 520 PUMA 260 course material; dynamics scaled from "
      "Corke's PUMA 560 by geometric similarity, s = 8/17 (mass s^3, inertia s^5, friction s^4)";
  r.estimated = true;
  return r;
}

std::vector<std::string> builtin_names() {
  return {"puma560", "puma260"};
}

RobotDescription builtin_description(const std::string& name) {
  if (name == "puma560") return puma560_description();
  if (name == "puma260") return puma260_description();
  throw InputError(fmt::format("unknown robot '{}' (built-in robots: {})", name,
                               fmt::join(builtin_names(), ", ")));
}

VecN puma_pose(const std::string& name) {
  VecN q(6);
  if (name == "qz")
    q << 0, 0, 0, 0, 0, 0;
  else if (name == "qr")
    q << 0, kPi / 2, -kPi / 2, 0, 0, 0;
  else if (name == "qs")
    q << 0, 0, -kPi / 2, 0, 0, 0;
  else if (name == "qn")
    q << 0, kPi / 4, kPi, 0, kPi / 4, 0;
  else
    throw InputError(fmt::format("unknown pose '{}' (known: qz, qr, qs, qn)", name));
  return q;
}

}  // namespace vsfc
