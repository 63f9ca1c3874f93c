#pragma once
// Cholesky factorisation of a small symmetric positive definite matrix (a joint-space inertia,
// n <= kMaxDof, or a 6 x 6 task-space one) and its solves, written out: Eigen's LLT on a run-time
// size takes its blocked path even at 6 x 6, three times slower than these loops. M is MatN or a
// fixed-size Eigen matrix. No allocation.
#include <cmath>

#include "vsfc/model/robot_model.hpp"

namespace vsfc {

/// L (n x n, lower triangle used) = the Cholesky factor of D: D = L L^T. False if D is not
/// positive definite (L is then partial).
template <class M>
bool cholesky(const M& D, M& L) {
  const int n = static_cast<int>(D.rows());
  L = D;
  for (int j = 0; j < n; ++j) {
    double d = L(j, j);
    for (int k = 0; k < j; ++k) d -= L(j, k) * L(j, k);
    if (!(d > 0)) return false;
    d = std::sqrt(d);
    L(j, j) = d;
    for (int i = j + 1; i < n; ++i) {
      double v = L(i, j);
      for (int k = 0; k < j; ++k) v -= L(i, k) * L(j, k);
      L(i, j) = v / d;
    }
  }
  return true;
}

/// Solves L y = b in place (x holds b on entry, y on return), column by column.
template <class M, class X>
void cholesky_forward_in_place(const M& L, X& x) {
  const int n = static_cast<int>(L.rows());
  for (int c = 0; c < x.cols(); ++c)
    for (int i = 0; i < n; ++i) {
      double v = x(i, c);
      for (int k = 0; k < i; ++k) v -= L(i, k) * x(k, c);
      x(i, c) = v / L(i, i);
    }
}

/// Solves L^T x = y in place (x holds y on entry), column by column.
template <class M, class X>
void cholesky_backward_in_place(const M& L, X& x) {
  const int n = static_cast<int>(L.rows());
  for (int c = 0; c < x.cols(); ++c)
    for (int i = n - 1; i >= 0; --i) {
      double v = x(i, c);
      for (int k = i + 1; k < n; ++k) v -= L(k, i) * x(k, c);
      x(i, c) = v / L(i, i);
    }
}

/// Solves L L^T x = b in place (x holds b on entry), for a column (or each column of) x.
template <class M, class X>
void cholesky_solve_in_place(const M& L, X& x) {
  cholesky_forward_in_place(L, x);
  cholesky_backward_in_place(L, x);
}

}  // namespace vsfc
