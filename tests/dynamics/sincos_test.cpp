// vsfc::sincos_rad against long double sinl/cosl (64-bit significand: its own error, below
// 2^-63 relative, is 2^-11 ulp of a double, so it serves as the exact value). The bound asserted
// is 0.82 ulp: the method's analysis gives about 0.5 ulp for the final rounding plus up to 0.3 ulp
// from the rounding of r^2 in cos. The largest measured is 0.793 ulp (28 M random points of other
// seeds), and 0.787 ulp next to (k + 1/2) pi/2 (an independent check against __float128 on every
// double within 3 ulp of those points agreed).
#include "vsfc/dynamics/sincos.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <vector>

namespace vsfc {
namespace {

// |got - exact| in units of the last place of the double nearest to exact.
double ulps(double got, long double exact) {
  const double e = static_cast<double>(exact);
  const double a = std::abs(e);
  const double ulp =
      a == 0 ? std::numeric_limits<double>::denorm_min() : std::nextafter(a, INFINITY) - a;
  return static_cast<double>(std::fabs(static_cast<long double>(got) - exact)) / ulp;
}

bool same_bits(double a, double b) {
  return std::memcmp(&a, &b, sizeof a) == 0;
}

// Joint angles as an arm meets them, wide sweeps, and the hard points of the reduction: the
// doubles next to every multiple of pi/2 below the reduction limit (r is tiny there and all its
// bits come from the reduction's tail), next to every (k + 1/2) pi/2 (|r| = pi/4, the largest
// polynomial errors), next to the limit itself, and tiny arguments.
std::vector<double> test_points() {
  std::vector<double> x;
  std::mt19937_64 gen(20261215);  // seeded: the same points every run
  std::uniform_real_distribution<double> joint(-2 * M_PI, 2 * M_PI), wide(-9e4, 9e4);
  for (int i = 0; i < 400000; ++i) x.push_back(joint(gen));
  for (int i = 0; i < 100000; ++i) x.push_back(wide(gen));
  for (int k = -64; k <= 64; ++k)
    for (int j = -50; j <= 50; ++j) x.push_back(k * M_PI_2 + j * 1e-14 * (1 + std::abs(k)));
  for (int e = -60; e < 3; ++e) x.push_back(std::ldexp(1.0, e)), x.push_back(-std::ldexp(1.3, e));
  const auto around = [&x](double c) {
    double lo = c, hi = c;
    x.push_back(c);
    for (int j = 0; j < 2; ++j) {
      lo = std::nextafter(lo, 0.0), hi = std::nextafter(hi, INFINITY);
      x.push_back(lo), x.push_back(hi);
    }
  };
  for (long k = 1; (k + 0.5) * M_PI_2 < kSincosReduceLimit; ++k) {
    around(static_cast<double>(k) * M_PI_2);
    around((static_cast<double>(k) + 0.5) * M_PI_2);
  }
  around(std::nextafter(kSincosReduceLimit, 0.0));
  return x;
}

// The largest errors and the misses of the nearest double over test_points(), against sinl and
// cosl; computed once for the two tests below.
struct Accuracy {
  double worst_s = 0, worst_c = 0;
  long miss = 0, total = 0;
};
const Accuracy& accuracy() {
  static const Accuracy a = [] {
    Accuracy r;
    for (double x : test_points()) {
      double s, c;
      sincos_rad(x, s, c);
      const long double xl = x, es = sinl(xl), ec = cosl(xl);
      r.worst_s = std::max(r.worst_s, ulps(s, es));
      r.worst_c = std::max(r.worst_c, ulps(c, ec));
      r.miss += (s != static_cast<double>(es)) + (c != static_cast<double>(ec));
      r.total += 2;
    }
    return r;
  }();
  return a;
}

TEST(Sincos, WithinPoint82UlpOfTheExactValues) {
  EXPECT_LT(accuracy().worst_s, 0.82);
  EXPECT_LT(accuracy().worst_c, 0.82);
  RecordProperty("worst_sin_ulp", std::to_string(accuracy().worst_s));
  RecordProperty("worst_cos_ulp", std::to_string(accuracy().worst_c));
}

TEST(Sincos, MostlyEqualToTheCorrectlyRoundedValue) {
  // A poor method could pass the ulp bound and still miss the nearest double often; this one
  // misses it on about 3 % of arguments (glibc on 0.1 %).
  EXPECT_LT(static_cast<double>(accuracy().miss) / static_cast<double>(accuracy().total), 0.06);
}

TEST(Sincos, OddAndEvenToTheBit) {
  for (double x : test_points()) {
    double s, c, s_neg, c_neg;
    sincos_rad(x, s, c);
    sincos_rad(-x, s_neg, c_neg);
    ASSERT_TRUE(same_bits(s_neg, -s)) << x;
    ASSERT_TRUE(same_bits(c_neg, c)) << x;
  }
}

TEST(Sincos, TheTwoLaneBatchEqualsTheScalarToTheBit) {
  std::vector<double> x = test_points();
  // Arguments that leave the fast path (zeros, tiny, huge, not finite) and its edges, each in
  // both lanes of a pair, beside an ordinary angle.
  const double special[] = {0.0,      -0.0, 1e-300, -3e-9, 0x1p-27,
                            -0x1p-28, 2e5,  -1e12,  1e22,  -3e300,
                            INFINITY, NAN,  1e5,    -1e5,  std::nextafter(1e5, 0.0)};
  // Positions 16 k and 16 k + 3 are lanes 0 and 1 of a pair in batches of 6; in batches of 7
  // the three positions fall on both lanes and on the odd last element.
  for (size_t k = 0; k < std::size(special); ++k)
    x[16 * k] = x[16 * k + 3] = x[16 * k + 9] = special[k];
  for (int n : {1, 6, 7}) {
    for (size_t i = 0; i + static_cast<size_t>(n) <= x.size(); i += static_cast<size_t>(n)) {
      double s[7], c[7];
      sincos_rad(&x[i], s, c, n);
      for (int j = 0; j < n; ++j) {
        double s1, c1;
        sincos_rad(x[i + static_cast<size_t>(j)], s1, c1);
        if (std::isnan(s1)) {
          ASSERT_TRUE(std::isnan(s[j]) && std::isnan(c[j]));
          continue;
        }
        ASSERT_TRUE(same_bits(s[j], s1) && same_bits(c[j], c1)) << x[i + static_cast<size_t>(j)];
      }
    }
  }
}

TEST(Sincos, ZerosTinyHugeAndNotFinite) {
  double s, c;
  sincos_rad(0.0, s, c);
  EXPECT_TRUE(same_bits(s, 0.0));
  EXPECT_EQ(c, 1.0);
  sincos_rad(-0.0, s, c);
  EXPECT_TRUE(same_bits(s, -0.0));  // the sign of a zero survives
  EXPECT_EQ(c, 1.0);
  sincos_rad(1e-10, s, c);
  EXPECT_EQ(s, 1e-10);  // sin x = x to the last bit below 2^-27
  EXPECT_EQ(c, 1.0);
  // Beyond the reduction's range the library's values are returned unchanged.
  for (double x : {1e5, -3.7e5, 1e22, -1.7e308}) {
    sincos_rad(x, s, c);
    EXPECT_EQ(s, std::sin(x));
    EXPECT_EQ(c, std::cos(x));
  }
  for (double x : {INFINITY, -INFINITY, NAN}) {
    sincos_rad(x, s, c);
    EXPECT_TRUE(std::isnan(s) && std::isnan(c));
  }
}

TEST(Sincos, ExactAtTheQuadrants) {
  // At the doubles nearest k pi/2 the values are those of the exact functions there: sin(pi) is
  // 1.2246e-16, not zero; the same holds for the largest k where x is still reduced exactly.
  for (int k : {1, 2, 3, 4, 17, 1000, 40000}) {
    const double x = k * M_PI_2;
    double s, c;
    sincos_rad(x, s, c);
    const long double xl = x;
    EXPECT_LT(ulps(s, sinl(xl)), 0.9) << k;
    EXPECT_LT(ulps(c, cosl(xl)), 0.9) << k;
  }
}

}  // namespace
}  // namespace vsfc
