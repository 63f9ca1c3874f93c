// The kernel of include/vsfc/dynamics/sincos.hpp. This file is compiled with -ffp-contract=off
// (CMakeLists.txt): the reduction's TwoSum and the compensated sums need every product rounded.
#include "vsfc/dynamics/sincos.hpp"

#include <cmath>
#include <type_traits>

#include "sincos_detail.hpp"

namespace vsfc {

namespace detail {

using lanes::I2;
using lanes::V2;

inline constexpr SincosConstants<double> kScalars = {
    kTwoOverPi,
    kRoundMagic,
    kPio2_1,
    kPio2_2,
    kPio2_3,
    1.0,
    0.5,
    {kS[0], kS[1], kS[2], kS[3], kS[4], kS[5], kS[6], kS[7]},
    {kC[0], kC[1], kC[2], kC[3], kC[4], kC[5], kC[6], kC[7]}};

template <class T>
inline const auto& sincos_constants() {
  if constexpr (std::is_same_v<T, double>)
    return kScalars;
  else
    return kLanes;
}

// The reduction and both polynomials for 2^-27 <= |x| < kSincosReduceLimit, on a double or on
// two lanes at once (the same operations in the same order: the lanes equal the scalar results).
// sin_r, cos_r: sin and cos of the reduced argument; t: x 2/pi + kRoundMagic, whose low bits
// are the quadrant n.
template <class T>
inline void sincos_kernel(T x, T& sin_r, T& cos_r, T& t) {
  const auto& k = sincos_constants<T>();
  t = x * k.two_over_pi + k.magic;
  const T nd = t - k.magic;  // nearest integer to 2x/pi
  // a is exact (Sterbenz); b exact; r0 + e = a - b exactly (TwoSum: |a| < |b| is possible when
  // x lies within 1e-5 of a multiple of pi/2).
  const T a = x - nd * k.pio2_1, b = nd * k.pio2_2;
  const T r0 = a - b, bv = r0 - a;
  const T e = (a - (r0 - bv)) + (-b - bv);
  const T lo = e - nd * k.pio2_3;
  const T r = r0 + lo, r_lo = lo - (r - r0);  // renormalised: |r_lo| <= ulp(r) / 2
  const T z = r * r;
  T p = z * k.s[7] + k.s[6], q = z * k.c[7] + k.c[6];
  for (int j = 5; j >= 0; --j) {
    p = z * p + k.s[j];
    q = z * q + k.c[j];
  }
  // sin(r + r_lo) = sin r + r_lo cos r; cos(r + r_lo) = cos r - r_lo sin r, to first order.
  sin_r = r + (r * z * p + r_lo * (k.one - k.half * z));
  const T hz = k.half * z, w = k.one - hz;  // w's rounding error goes back in below
  cos_r = w + (((k.one - w) - hz) + (z * z * q - r * r_lo));
}

inline bool sincos_fast_range(double x) {
  return std::abs(x) >= 0x1p-27 && std::abs(x) < kSincosReduceLimit;
}

}  // namespace detail

void sincos_rad(double x, double& s, double& c) {
  using namespace detail;
  if (!sincos_fast_range(x)) {
    if (std::abs(x) < 0x1p-27) {  // x^3 / 6 < ulp(x) / 2; keeps the sign of a zero
      s = x;
      c = 1.0;
    } else {  // large or not finite
      s = std::sin(x);
      c = std::cos(x);
    }
    return;
  }
  double sin_r, cos_r, t;
  sincos_kernel(x, sin_r, cos_r, t);
  long long n;
  __builtin_memcpy(&n, &t, sizeof n);
  switch (n & 3) {
    case 0:
      s = sin_r, c = cos_r;
      break;
    case 1:
      s = cos_r, c = -sin_r;
      break;
    case 2:
      s = -sin_r, c = -cos_r;
      break;
    default:
      s = -cos_r, c = sin_r;
  }
}

void sincos_rad(const double* x, double* s, double* c, int n) {
  using namespace detail;
  int i = 0;
  for (; i + 1 < n; i += 2) {
    if (!sincos_fast_range(x[i]) || !sincos_fast_range(x[i + 1])) {
      sincos_rad(x[i], s[i], c[i]);
      sincos_rad(x[i + 1], s[i + 1], c[i + 1]);
      continue;
    }
    const V2 xv = lanes::load2(x + i);
    V2 sin_r, cos_r, t;
    sincos_kernel(xv, sin_r, cos_r, t);
    // Quadrant n = the low bits of t: n odd swaps sin and cos; bit 1 of n negates sin, bit 1
    // of n + 1 negates cos.
    const I2 nb = reinterpret_cast<I2>(t);
    const I2 swap = -(nb & 1);
    const I2 si = reinterpret_cast<I2>(sin_r), ci = reinterpret_cast<I2>(cos_r);
    const I2 s_mag = (ci & swap) | (si & ~swap), c_mag = (si & swap) | (ci & ~swap);
    const V2 sv = reinterpret_cast<V2>(s_mag ^ ((nb & 2) << 62));
    const V2 cv = reinterpret_cast<V2>(c_mag ^ (((nb + 1) & 2) << 62));
    s[i] = sv[0], s[i + 1] = sv[1];
    c[i] = cv[0], c[i + 1] = cv[1];
  }
  if (i < n) sincos_rad(x[i], s[i], c[i]);
}

}  // namespace vsfc
