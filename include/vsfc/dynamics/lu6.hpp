#pragma once
// LU factorisation with partial pivoting of a 6 x 6 matrix (a 6-joint arm's Jacobian) and its
// solve, written out: Eigen's PartialPivLU takes a run-time-strided path at this size, 1.6 k
// instructions a controller tick. The factors are Eigen's to the bit (same pivots, same
// operations); the determinant is the product of the pivots in order, which can differ from
// Eigen's pairwise product by an ulp. No allocation.
#include <Eigen/Core>
#include <array>
#include <cmath>
#include <utility>

namespace vsfc {

/// A = its factors in place (P A = L U, L unit lower below the diagonal, U on and above it; the
/// largest |pivot| of each column, the first on ties; perm[i] is the original row of row i);
/// returns det A (0 when a pivot is exactly 0: the factors are then partial).
inline double lu6(Eigen::Matrix<double, 6, 6>& A, std::array<int, 6>& perm) {
  double det = 1;
  for (int i = 0; i < 6; ++i) perm[static_cast<size_t>(i)] = i;
  for (int k = 0; k < 6; ++k) {
    int p = k;
    double best = std::abs(A(k, k));
    for (int i = k + 1; i < 6; ++i)
      if (std::abs(A(i, k)) > best) best = std::abs(A(i, k)), p = i;
    if (p != k) {
      A.row(k).swap(A.row(p));
      std::swap(perm[static_cast<size_t>(k)], perm[static_cast<size_t>(p)]);
      det = -det;
    }
    const double pivot = A(k, k);
    det *= pivot;
    if (pivot == 0) continue;  // singular: det is 0, and the caller takes the damped path
    for (int i = k + 1; i < 6; ++i) A(i, k) /= pivot;
    for (int j = k + 1; j < 6; ++j)
      for (int i = k + 1; i < 6; ++i) A(i, j) -= A(i, k) * A(k, j);
  }
  return det;
}

/// x = A^-1 b from lu6()'s factors.
inline Eigen::Matrix<double, 6, 1> lu6_solve(const Eigen::Matrix<double, 6, 6>& LU,
                                             const std::array<int, 6>& perm,
                                             const Eigen::Matrix<double, 6, 1>& b) {
  Eigen::Matrix<double, 6, 1> x;
  for (int i = 0; i < 6; ++i) x[i] = b[perm[static_cast<size_t>(i)]];
  for (int j = 0; j < 6; ++j)  // L y = P b, column by column
    for (int i = j + 1; i < 6; ++i) x[i] -= LU(i, j) * x[j];
  for (int j = 5; j >= 0; --j) {  // U x = y
    x[j] /= LU(j, j);
    for (int i = 0; i < j; ++i) x[i] -= LU(i, j) * x[j];
  }
  return x;
}

}  // namespace vsfc
