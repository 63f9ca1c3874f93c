#pragma once
// Cholesky factorisation of a small symmetric positive definite matrix (a joint-space inertia,
// n <= kMaxDof, or a 6 x 6 task-space one) and its solves, written out: Eigen's LLT on a run-time
// size takes its blocked path even at 6 x 6, three times slower than these loops. The loops work
// on column-major arrays; N > 0 makes the size a compile-time constant so that the short loops
// unroll (forward_dynamics uses 6 and 7). No allocation.
#include <cmath>

#include "vsfc/dynamics/fixed_size.hpp"
#include "vsfc/model/robot_model.hpp"

namespace vsfc {

/// L = the lower Cholesky factor of D (both n x n, column-major, leading dimension n; L's upper
/// triangle is D's). False if D is not positive definite (L is then partial).
template <int N = 0>
bool cholesky_raw(const double* D, double* L, int n_run) {
  const int n = N > 0 ? N : n_run;
  for (int k = 0; k < n * n; ++k) L[k] = D[k];
#pragma GCC unroll 8
  for (int j = 0; j < n; ++j) {
    double d = L[j + n * j];
#pragma GCC unroll 8
    for (int k = 0; k < j; ++k) d -= L[j + n * k] * L[j + n * k];
    if (!(d > 0)) return false;
    d = std::sqrt(d);
    L[j + n * j] = d;
#pragma GCC unroll 8
    for (int i = j + 1; i < n; ++i) {
      double v = L[i + n * j];
#pragma GCC unroll 8
      for (int k = 0; k < j; ++k) v -= L[i + n * k] * L[j + n * k];
      L[i + n * j] = v / d;
    }
  }
  return true;
}

/// Solves L y = b for one vector in place (x holds b on entry, y on return).
template <int N = 0>
void cholesky_forward_raw(const double* L, double* x, int n_run) {
  const int n = N > 0 ? N : n_run;
#pragma GCC unroll 8
  for (int i = 0; i < n; ++i) {
    double v = x[i];
#pragma GCC unroll 8
    for (int k = 0; k < i; ++k) v -= L[i + n * k] * x[k];
    x[i] = v / L[i + n * i];
  }
}

/// Solves L^T x = y for one vector in place (x holds y on entry).
template <int N = 0>
void cholesky_backward_raw(const double* L, double* x, int n_run) {
  const int n = N > 0 ? N : n_run;
#pragma GCC unroll 8
  for (int i = n - 1; i >= 0; --i) {
    double v = x[i];
#pragma GCC unroll 8
    for (int k = i + 1; k < n; ++k) v -= L[k + n * i] * x[k];
    x[i] = v / L[i + n * i];
  }
}

/// L (n x n, lower triangle used) = the Cholesky factor of D: D = L L^T. False if D is not
/// positive definite (L is then partial). M: MatN or a fixed-size square matrix.
template <class M>
bool cholesky(const M& D, M& L) {
  L.resize(D.rows(), D.cols());
  const int n = static_cast<int>(D.rows());
  return with_fixed_size<kFixedRows<M>>(
      n, [&](auto N) { return cholesky_raw<N()>(D.data(), L.data(), n); });
}

/// Solves L y = b (kForward) or L^T x = y (else) in place, column by column (x's columns
/// contiguous: a vector or a column-major matrix).
template <bool kForward, class M, class X>
void cholesky_substitute_in_place(const M& L, X& x) {
  const int n = static_cast<int>(L.rows());
  with_fixed_size<kFixedRows<M>>(n, [&](auto N) {
    for (int c = 0; c < x.cols(); ++c) {
      if constexpr (kForward)
        cholesky_forward_raw<N()>(L.data(), &x(0, c), n);
      else
        cholesky_backward_raw<N()>(L.data(), &x(0, c), n);
    }
  });
}

/// Solves L y = b in place (x holds b on entry, y on return).
template <class M, class X>
void cholesky_forward_in_place(const M& L, X& x) {
  cholesky_substitute_in_place<true>(L, x);
}

/// Solves L^T x = y in place (x holds y on entry).
template <class M, class X>
void cholesky_backward_in_place(const M& L, X& x) {
  cholesky_substitute_in_place<false>(L, x);
}

/// Solves L L^T x = b in place (x holds b on entry), for a column (or each column of) x.
template <class M, class X>
void cholesky_solve_in_place(const M& L, X& x) {
  cholesky_forward_in_place(L, x);
  cholesky_backward_in_place(L, x);
}

}  // namespace vsfc
