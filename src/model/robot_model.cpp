#include "vsfc/model/robot_model.hpp"

#include <fmt/format.h>

#include <Eigen/Eigenvalues>
#include <cmath>

#include "vsfc/util/errors.hpp"

namespace vsfc {

Eigen::Matrix3d parallel_axis(double mass_kg, const Eigen::Vector3d& r) {
  return mass_kg * (r.squaredNorm() * Eigen::Matrix3d::Identity() - r * r.transpose());
}

Eigen::Matrix3d inertia_from_6(const Eigen::Matrix<double, 6, 1>& I) {
  Eigen::Matrix3d M;
  M << I[0], I[3], I[5],  //
      I[3], I[1], I[4],   //
      I[5], I[4], I[2];
  return M;
}

Eigen::Matrix<double, 6, 1> inertia_to_6(const Eigen::Matrix3d& I) {
  Eigen::Matrix<double, 6, 1> v;
  v << I(0, 0), I(1, 1), I(2, 2), I(0, 1), I(1, 2), I(0, 2);
  return v;
}

void set_dh_kinematics(JointSpec& joint, const DhRow& row, DhConvention convention) {
  using Eigen::AngleAxisd;
  using Eigen::Translation3d;
  using Eigen::Vector3d;
  const Eigen::Isometry3d tz(Translation3d(0, 0, row.d_m));
  const Eigen::Isometry3d tx(Translation3d(row.a_m, 0, 0));
  const Eigen::Isometry3d rx(AngleAxisd(row.alpha_rad, Vector3d::UnitX()));
  joint.axis = Vector3d::UnitZ();
  joint.offset_rad = row.offset_rad;
  if (convention == DhConvention::kStandard) {
    joint.pre = Eigen::Isometry3d::Identity();
    joint.post = tz * tx * rx;
  } else {
    joint.pre = rx * tx * tz;
    joint.post = Eigen::Isometry3d::Identity();
  }
}

namespace {

bool finite(const Eigen::Isometry3d& T) {
  return T.matrix().allFinite();
}

void check_transform(const Eigen::Isometry3d& T, const std::string& what) {
  if (!finite(T)) throw InputError(fmt::format("{}: transform has a non-finite entry", what));
  const Eigen::Matrix3d R = T.linear();
  if ((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() > 1e-9 || R.determinant() < 0)
    throw InputError(fmt::format("{}: rotation part is not a proper rotation", what));
}

void check_joint(const JointSpec& j, int i) {
  const std::string where = fmt::format("joint {} ('{}')", i + 1, j.name);
  check_transform(j.pre, where + " pre transform");
  check_transform(j.post, where + " post transform");
  if (!j.axis.allFinite() || std::abs(j.axis.norm() - 1.0) > 1e-9)
    throw InputError(fmt::format("{}: axis must be a unit vector, got [{}, {}, {}]", where,
                                 j.axis.x(), j.axis.y(), j.axis.z()));
  auto require = [&](bool ok, const char* field, double v, const char* range) {
    if (!ok)
      throw InputError(
          fmt::format("{}: {} = {} is out of range (allowed: {})", where, field, v, range));
  };
  const auto& L = j.link;
  require(std::isfinite(j.offset_rad), "offset_rad", j.offset_rad, "finite");
  require(std::isfinite(L.mass_kg) && L.mass_kg >= 0, "mass_kg", L.mass_kg, ">= 0, finite");
  if (!L.com_m.allFinite()) throw InputError(where + ": com_m has a non-finite entry");
  if (!L.inertia_kg_m2.allFinite())
    throw InputError(where + ": inertia_kg_m2 has a non-finite entry");
  if ((L.inertia_kg_m2 - L.inertia_kg_m2.transpose()).norm() > 1e-12)
    throw InputError(where + ": inertia_kg_m2 is not symmetric");
  const Eigen::Vector3d ev =
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(L.inertia_kg_m2).eigenvalues();
  const double tol = 1e-12 * std::max(1.0, ev.cwiseAbs().maxCoeff());
  require(ev.minCoeff() >= -tol, "inertia_kg_m2 (smallest principal moment)", ev.minCoeff(),
          ">= 0: positive semidefinite");
  // No triangle-inequality check: published models lump axis inertias into massless links
  // (the PUMA 560's link 1 is I = diag(0, 0.35, 0) with m = 0).
  require(std::isfinite(j.rotor_inertia_kg_m2) && j.rotor_inertia_kg_m2 >= 0, "rotor_inertia_kg_m2",
          j.rotor_inertia_kg_m2, ">= 0, finite");
  require(std::isfinite(j.gear_ratio) && j.gear_ratio != 0, "gear_ratio", j.gear_ratio,
          "finite, non-zero");
  require(std::isfinite(j.viscous_motor_N_m_s_per_rad) && j.viscous_motor_N_m_s_per_rad >= 0,
          "viscous_motor_N_m_s_per_rad", j.viscous_motor_N_m_s_per_rad, ">= 0, finite");
  require(std::isfinite(j.coulomb_pos_motor_N_m) && j.coulomb_pos_motor_N_m >= 0,
          "coulomb_pos_motor_N_m", j.coulomb_pos_motor_N_m, ">= 0, finite");
  require(std::isfinite(j.coulomb_neg_motor_N_m) && j.coulomb_neg_motor_N_m <= 0,
          "coulomb_neg_motor_N_m", j.coulomb_neg_motor_N_m, "<= 0, finite");
  require(!std::isnan(j.q_min_rad), "q_min_rad", j.q_min_rad, "a number");
  require(!std::isnan(j.q_max_rad), "q_max_rad", j.q_max_rad, "a number");
  require(j.q_min_rad < j.q_max_rad, "q_min_rad", j.q_min_rad,
          fmt::format("< q_max_rad = {}", j.q_max_rad).c_str());
  require(j.qd_max_rad_s > 0, "qd_max_rad_s", j.qd_max_rad_s, "> 0 (inf for none)");
  require(j.tau_max_N_m > 0, "tau_max_N_m", j.tau_max_N_m, "> 0 (inf for none)");
}

/// Rotation taking +z onto the unit vector a.
Eigen::Matrix3d z_onto(const Eigen::Vector3d& a) {
  return Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), a).toRotationMatrix();
}

unsigned char nonzero_mask(const Eigen::Vector3d& v) {
  return static_cast<unsigned char>((v[0] != 0.0 ? 1 : 0) | (v[1] != 0.0 ? 2 : 0) |
                                    (v[2] != 0.0 ? 4 : 0));
}

void classify(RobotModel::Body& b) {
  using Rotation = RobotModel::Body::Rotation;
  const Eigen::Matrix3d& R = b.R_parent;
  // Exact tests: the kernels' shortcuts are then exactly the generic products.
  const bool x_fixed =
      R(0, 0) == 1.0 && R(1, 0) == 0.0 && R(2, 0) == 0.0 && R(0, 1) == 0.0 && R(0, 2) == 0.0;
  if (R == Eigen::Matrix3d::Identity())
    b.r_parent_kind = Rotation::kIdentity;
  else if (x_fixed)
    b.r_parent_kind = Rotation::kAboutX;
  else
    b.r_parent_kind = Rotation::kGeneral;
  b.p_parent_nonzero = nonzero_mask(b.p_parent);
  b.com_nonzero = nonzero_mask(b.com_m);
  const Eigen::Matrix3d& I = b.inertia_com;
  b.inertia_diagonal = I(0, 1) == 0.0 && I(1, 0) == 0.0 && I(0, 2) == 0.0 && I(2, 0) == 0.0 &&
                       I(1, 2) == 0.0 && I(2, 1) == 0.0;
}

}  // namespace

RobotModel::RobotModel(RobotDescription description) : desc_(std::move(description)) {
  n_ = static_cast<int>(desc_.joints.size());
  if (n_ < 1 || n_ > kMaxDof)
    throw InputError(fmt::format("robot '{}': {} joints; allowed 1..{}", desc_.name, n_, kMaxDof));
  check_transform(desc_.base, "base transform");
  check_transform(desc_.tool, "tool transform");
  if (!desc_.gravity_m_s2.allFinite()) throw InputError("gravity_m_s2 has a non-finite entry");
  for (int i = 0; i < n_; ++i) check_joint(desc_.joints[static_cast<size_t>(i)], i);

  // Body frame B_i = L_{i-1} * pre_i * Q_i * Rz(q_i + offset_i), with Q_i turning z onto the axis,
  // so L_i = B_i * (Q_i^T post_i). The parent-to-body transform at q = 0 is
  // M_i = (Q_{i-1}^T post_{i-1}) pre_i Q_i Rz(offset_i), with the base transform for i = 0.
  bodies_.resize(static_cast<size_t>(n_));
  Eigen::Isometry3d prev_B_to_link = desc_.base;
  for (int i = 0; i < n_; ++i) {
    const JointSpec& j = desc_.joints[static_cast<size_t>(i)];
    Eigen::Isometry3d Q = Eigen::Isometry3d::Identity();
    Q.linear() = z_onto(j.axis.normalized());
    const Eigen::Isometry3d M =
        prev_B_to_link * j.pre * Q * Eigen::AngleAxisd(j.offset_rad, Eigen::Vector3d::UnitZ());
    Body& b = bodies_[static_cast<size_t>(i)];
    b.R_parent = M.linear();
    b.p_parent = M.translation();
    b.B_to_link = Q.inverse() * j.post;
    b.mass_kg = j.link.mass_kg;
    b.com_m = b.B_to_link * j.link.com_m;
    const Eigen::Matrix3d R = b.B_to_link.linear();
    b.inertia_com = R * j.link.inertia_kg_m2 * R.transpose();
    const double G = j.gear_ratio;
    b.rotor_joint_kg_m2 = j.rotor_inertia_kg_m2 * G * G;
    b.viscous_joint = j.viscous_motor_N_m_s_per_rad * G * G;
    b.coulomb_pos_joint = std::abs(G) * j.coulomb_pos_motor_N_m;
    b.coulomb_neg_joint = std::abs(G) * j.coulomb_neg_motor_N_m;
    prev_B_to_link = b.B_to_link;
    classify(b);
  }
  tool_in_last_ = bodies_.back().B_to_link * desc_.tool;
}

}  // namespace vsfc
