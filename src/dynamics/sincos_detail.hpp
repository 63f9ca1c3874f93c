#pragma once
// Internal to src/dynamics/sincos*.cpp: the constants of vsfc::sincos_rad.
#include "lanes.hpp"

namespace vsfc::detail {

// pi/2 = P1 + P2 + P3 (+ 1e-37): P1 and P2 have 31 and 32 significant bits, so n P1 and n P2
// are exact for |n| < 2^21.
inline constexpr double kPio2_1 = 0x1.921fb544p+0;
inline constexpr double kPio2_2 = 0x1.0b4611a6p-34;
inline constexpr double kPio2_3 = 0x1.3198a2e037073p-69;
inline constexpr double kTwoOverPi = 0x1.45f306dc9c883p-1;
inline constexpr double kRoundMagic = 0x1.8p52;  // x + 1.5 2^52 - 1.5 2^52 rounds x to an integer

// (1/k!) with the Taylor series' signs: sin r = r + r^3 P(r^2), cos r = 1 - r^2/2 + r^4 Q(r^2).
inline constexpr double kS[8] = {
    -0x1.5555555555555p-3,  0x1.1111111111111p-7,  -0x1.a01a01a01a01ap-13, 0x1.71de3a556c734p-19,
    -0x1.ae64567f544e4p-26, 0x1.6124613a86d09p-33, -0x1.ae7f3e733b81fp-41, 0x1.952c77030ad4ap-49};
inline constexpr double kC[8] = {
    0x1.5555555555555p-5,  -0x1.6c16c16c16c17p-10, 0x1.a01a01a01a01ap-16, -0x1.27e4fb7789f5cp-22,
    0x1.1eed8eff8d898p-29, -0x1.93974a8c07c9dp-37, 0x1.ae7f3e733b81fp-45, -0x1.6827863b97d97p-53};

// The constants the kernel reads, as doubles (T = double) or in both lanes (T = lanes::V2).
template <class T>
struct SincosConstants {
  T two_over_pi, magic, pio2_1, pio2_2, pio2_3, one, half, s[8], c[8];
};

/// The two-lane table, stored whole. Defined in sincos_lanes.cpp, out of the compiler's sight:
/// when it sees two equal lanes it loads one and broadcasts it at every use (twice the work).
extern const SincosConstants<lanes::V2> kLanes;

}  // namespace vsfc::detail
