// The written-out 6 x 6 LU of the controller's 6-joint path (vsfc/dynamics/lu6.hpp) against
// Eigen's PartialPivLU: the same factors and pivots to the bit, the solve to round-off, the
// determinant to a few ulps, and an exact zero pivot reported as det 0.
#include "vsfc/dynamics/lu6.hpp"

#include <gtest/gtest.h>

#include <Eigen/LU>

#include "common/random.hpp"

namespace vsfc {
namespace {

using Mat6 = Eigen::Matrix<double, 6, 6>;
using V6 = Eigen::Matrix<double, 6, 1>;

/// Checks lu6 on A against Eigen: factors bitwise, row order, solve and determinant.
void expect_as_eigen(const Mat6& A, const V6& b, const char* what) {
  const Eigen::PartialPivLU<Mat6> ref(A);
  Mat6 LU = A;
  std::array<int, 6> perm;
  const double det = lu6(LU, perm);
  EXPECT_EQ(LU, ref.matrixLU()) << what;
  Mat6 PA;  // lu6's row order applied to A: Eigen's P A
  for (int i = 0; i < 6; ++i) PA.row(i) = A.row(perm[static_cast<size_t>(i)]);
  EXPECT_EQ(PA, Mat6(ref.permutationP() * A)) << what;
  const double dref = ref.determinant();
  EXPECT_NEAR(det, dref, 8 * std::numeric_limits<double>::epsilon() * std::abs(dref)) << what;
  const V6 x = lu6_solve(LU, perm, b), xr = ref.solve(b);
  EXPECT_LE((x - xr).norm(), 1e-12 * (1 + xr.norm())) << what;
  EXPECT_LE((A * x - b).norm(), 1e-10 * (1 + A.norm() * x.norm())) << what;
}

TEST(Lu6, FactorsAsEigenOnRandomAndStructuredMatrices) {
  test::Rng rng(11);
  for (int trial = 0; trial < 200; ++trial) {
    Mat6 A;
    for (int i = 0; i < 36; ++i) A.data()[i] = rng.uniform(-2, 2);
    const V6 b = rng.wrench(3);
    expect_as_eigen(A, b, "random");
    Mat6 Z = A;  // a zero where the first pivot would be: pivoting must swap rows
    Z(0, 0) = 0;
    expect_as_eigen(Z, b, "zero corner");
    Mat6 T = A;  // ties in |pivot|: the first of them wins, as in Eigen
    T(2, 0) = -T(4, 0);
    T(0, 0) = 0.5 * T(4, 0);
    expect_as_eigen(T, b, "ties");
    Mat6 P = A;  // a permuted upper triangle: every column needs its own swap
    P.setZero();
    for (int i = 0; i < 6; ++i)
      for (int j = i; j < 6; ++j) P(5 - i, j) = A(i, j) + (i == j ? 3.0 : 0.0);
    expect_as_eigen(P, b, "permuted triangle");
  }
}

TEST(Lu6, AnExactZeroPivotGivesDeterminantZero) {
  test::Rng rng(12);
  Mat6 A;
  for (int i = 0; i < 36; ++i) A.data()[i] = rng.uniform(-1, 1);
  A.col(3).setZero();  // singular: the controller must take its damped path
  std::array<int, 6> perm;
  EXPECT_EQ(lu6(A, perm), 0.0);
}

}  // namespace
}  // namespace vsfc
