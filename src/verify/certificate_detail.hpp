#pragma once
// Internals of the certificate (certificate.cpp) that are claimed bitwise equal to a plain
// per-row computation: exposed to the tests that check that claim, not part of the interface.
#include <Eigen/Dense>
#include <vector>

namespace vsfc {

struct Case;

namespace detail {

using Row3 = Eigen::RowVector3d;

/// sum_{n >= 0} |c F^n v| with a rigorous tail, for each row c of `cs` (into `out`): once
/// ||F^N||_F = p < 1, the rest is at most ||c|| p / (1 - p) sum_{i < N} ||F^i v||. The states mix
/// units (N, m, m/s), so ||c|| can be 1e5 times the terms: iterate until that tail is below 1e-12
/// of the sum. Infinite if F is not contracting in time. The rows share the iterates F^n v, their
/// norms and the tail's ||F^N||: one pass for all, each sum stopped at its own term (the same
/// terms in the same order as a pass of its own).
void l1(const std::vector<Row3>& cs, const Eigen::Matrix3d& F, const Eigen::Vector3d& v,
        std::vector<double>& out);

/// The transient after reaching, tr(m) = max_j Jb |c_j Ft^(m-1) q| + |c_j Ft^m| eta for m >= 1
/// (Jb = J / beta), exactly up to Mused (the first m > 8 with ||Ft^m|| < 1e-12, else M), then
/// bounded through sup_n ||Ft^n|| <= K0 (the largest of the first Mused).
struct Transient {
  std::vector<double> tr;  ///< tr[m] for 1 <= m <= Mused; tr[0] = 0
  long Mused = 0;
  double K0 = 1;    ///< max(1, ||Ft^m||_F) over 1 <= m <= Mused
  double pM1 = 1;   ///< ||Ft^(Mused - 1)||_F
  double tail = 0;  ///< bound on tr(m) for every m > Mused; infinite if ||Ft^Mused|| >= 1
};
Transient transient(const std::vector<Row3>& c, const Eigen::Matrix3d& Ft, const Eigen::Vector3d& q,
                    const Eigen::Vector3d& eta, double Jb, long M);

/// The reduced loop of a case at one environment, as the certificate builds it:
/// eta_(k+1) = F eta_k + q z_k, h_(k+1) = h_k + alpha eta_k - beta z_k, the force rows c_j of
/// the position ticks, Ft = F + q alpha / beta, and |z| = u0.
struct ReducedModel {
  Eigen::Matrix3d F, Ft;
  Eigen::Vector3d q;
  Row3 alpha;
  double beta = 0, u0 = 0;
  std::vector<Row3> c;
};
ReducedModel reduced_model(const Case& c, double Ke, double De);

}  // namespace detail
}  // namespace vsfc
