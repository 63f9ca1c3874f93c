#pragma once
// sin and cos of joint angles (rad) together, for forward kinematics. glibc's sincos takes about
// 135 instructions a call on joint angles; the batch below about 67 an angle, two at a time. The
// largest error found is 0.793 ulp of the exact value (the tests measure the largest error against
// long double and how often it misses the nearest double), and one build gives the same values
// on every CPU: glibc picks its FMA or SSE2 variant at run time, while src/dynamics/sincos.cpp
// is plain IEEE double arithmetic compiled with -ffp-contract=off (no FMA contraction, whatever
// -march a build adds; -ffast-math would break it).
//
// Method: Cody-Waite reduction x = n pi/2 + r with pi/2 in three parts (r kept as a
// double-double r + r_lo), then Taylor polynomials of sin and cos on |r| <= pi/4 (truncation
// below 1e-19 relative there), then the quadrant n mod 4. |x| < 2^-27 gives (x, 1) exactly
// rounded; |x| >= kSincosReduceLimit and non-finite x go to std::sin and std::cos.
namespace vsfc {

/// Up to this |x| (rad) the three-part pi/2 keeps the result within 0.8 ulp (at 1e6 the
/// error would reach 1.06 ulp); beyond it std::sin and std::cos are used.
inline constexpr double kSincosReduceLimit = 1e5;

/// s = sin x, c = cos x (x in rad).
void sincos_rad(double x, double& s, double& c);

/// s[i] = sin x[i], c[i] = cos x[i] for i < n (x in rad), two at a time (SSE2): the same values
/// as the scalar sincos_rad, in half its instructions. No allocation.
void sincos_rad(const double* x, double* s, double* c, int n);

}  // namespace vsfc
