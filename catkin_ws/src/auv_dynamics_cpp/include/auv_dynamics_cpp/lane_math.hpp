// Arithmetic that is written once and runs on one vehicle (double) or on four
// vehicles at a time (Pack, a GCC/Clang vector of four doubles), bit for bit
// the same per lane.
//
// Why: the batch steps thousands of vehicles; the same per-vehicle formulas
// over a structure of arrays let the compiler emit SIMD code (SSE2 by
// default, AVX2 in the clone that is picked at run time on CPUs that have it)
// without a second copy of the physics. Bit-identity across lanes, machines
// and instruction sets holds because every operation is a plain IEEE add,
// multiply, divide or compare in a fixed order: the library is built with
// -ffp-contract=off (no fused multiply-add) and sin/cos are computed here
// rather than by the C library (whose results differ between versions and
// which cannot run on a vector).
//
// sinCos: argument reduction by multiples of pi/2 in three parts (Cody and
// Waite), then the minimax polynomials of fdlibm's kernel sine and cosine on
// [-pi/4, pi/4]. Accurate to about one unit in the last place for |x| below
// 1e5, far more than the world needs (its angles stay within a few pi).
#pragma once

#include <cstdint>
#include <cstring>

#include "auv_dynamics_cpp/angles.hpp"

namespace auv {

// Forced inlining: the lane functions must be compiled inside the caller's
// instruction-set clone (stepLanes), not called across it.
#define AUV_LANE_INLINE inline __attribute__((always_inline))

constexpr int kPackLanes = 4;
typedef double Pack __attribute__((vector_size(8 * kPackLanes)));
typedef std::int64_t PackMask __attribute__((vector_size(8 * kPackLanes)));

AUV_LANE_INLINE Pack splat(double a) { return Pack{} + a; }
AUV_LANE_INLINE Pack loadPack(const double* p) {
  Pack v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
AUV_LANE_INLINE void storePack(double* p, Pack v) { std::memcpy(p, &v, sizeof v); }

// Lane-wise selection: m ? a : b. For double the mask is a bool.
AUV_LANE_INLINE double select(bool m, double a, double b) { return m ? a : b; }
AUV_LANE_INLINE Pack select(PackMask m, Pack a, Pack b) { return m ? a : b; }

AUV_LANE_INLINE double absLane(double a) {
  std::uint64_t b;
  std::memcpy(&b, &a, sizeof b);
  b &= 0x7FFFFFFFFFFFFFFFULL;
  std::memcpy(&a, &b, sizeof a);
  return a;
}
AUV_LANE_INLINE Pack absLane(Pack a) { return (Pack)((PackMask)a & 0x7FFFFFFFFFFFFFFFLL); }

// std::max(v, lo) then std::min(., hi), with the same tie rules.
template <typename T, typename L>
AUV_LANE_INLINE T clampLane(T v, L lo, L hi) {
  const T a = select(v < lo, T{} + lo, v);
  return select(hi < a, T{} + hi, a);
}

namespace lane_detail {
// Bits of the quadrant number: x * 2/pi + 1.5 * 2^52 rounds to an integer
// whose low bits sit at the bottom of the mantissa.
AUV_LANE_INLINE std::int64_t lowBits(double t) {
  std::int64_t b;
  std::memcpy(&b, &t, sizeof b);
  return b;
}
AUV_LANE_INLINE PackMask lowBits(Pack t) { return (PackMask)t; }
AUV_LANE_INLINE bool isSet(std::int64_t q, std::int64_t bit) { return (q & bit) != 0; }
AUV_LANE_INLINE PackMask isSet(PackMask q, std::int64_t bit) { return (q & bit) != 0; }
}  // namespace lane_detail

// s = sin(x), c = cos(x).
template <typename T>
AUV_LANE_INLINE void sinCos(T x, T& s, T& c) {
  constexpr double kTwoOverPi = 6.36619772367581382433e-01;
  constexpr double kShift = 6755399441055744.0;  // 1.5 * 2^52
  // pi/2 = P1 + P2 + P3; P1 and P2 have 33 significant bits, so k * P1 and
  // k * P2 are exact for |k| < 2^20.
  constexpr double P1 = 1.57079632673412561417e+00;
  constexpr double P2 = 6.07710050630396597660e-11;
  constexpr double P3 = 2.02226624879595063154e-21;
  const T t = x * kTwoOverPi + kShift;
  const T k = t - kShift;
  const auto q = lane_detail::lowBits(t);
  const T r = ((x - k * P1) - k * P2) - k * P3;
  const T z = r * r;
  // Kernel sine: r + r^3 (S1 + z S2 + ... + z^5 S6).
  constexpr double S1 = -1.66666666666666324348e-01, S2 = 8.33333333332248946124e-03, S3 = -1.98412698298579493134e-04,
                   S4 = 2.75573137070700676789e-06, S5 = -2.50507602534068634195e-08, S6 = 1.58969099521155010221e-10;
  const T sp = S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)));
  const T sr = r + (z * r) * (S1 + z * sp);
  // Kernel cosine: 1 - z/2 + z^2 (C1 + ... + z^5 C6), the 1 - z/2 part
  // summed so that its rounding error is recovered.
  constexpr double C1 = 4.16666666666666019037e-02, C2 = -1.38888888888741095749e-03, C3 = 2.48015872894767294178e-05,
                   C4 = -2.75573143513906633035e-07, C5 = 2.08757232129817482790e-09, C6 = -1.13596475577881948265e-11;
  const T cp = z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6)))));
  const T hz = 0.5 * z;
  const T w = 1.0 - hz;
  const T cr = w + (((1.0 - w) - hz) + z * cp);
  // Quadrant: 0 (s, c), 1 (c, -s), 2 (-s, -c), 3 (-c, s).
  const auto odd = lane_detail::isSet(q, 1);
  const auto high = lane_detail::isSet(q, 2);
  const T s0 = select(odd, cr, sr);
  const T c0 = select(odd, -sr, cr);
  s = select(high, -s0, s0);
  c = select(high, -c0, c0);
}

// wrapAngle (angles.hpp) for one lane or four, with its bits: there the
// remainder fmod(a + pi, 2 pi) is exact, and so is a + pi -+ 2 pi while
// |a + pi| < 4 pi (Sterbenz); a pack with a lane beyond that (or NaN) is
// wrapped lane by lane with fmod.
AUV_LANE_INLINE double wrapLane(double a) { return wrapAngle(a); }
AUV_LANE_INLINE Pack wrapLane(Pack a) {
  const Pack b = a + kPi;
  const PackMask inside = (a > -kPi) & (a <= kPi);
  const PackMask near = (b < 2.0 * kTwoPi) & (b > -2.0 * kTwoPi);
  const PackMask ok = inside | near;
  bool all = true;
  for (int l = 0; l < kPackLanes; ++l) all &= ok[l] != 0;
  if (!all) {
    Pack w;
    for (int l = 0; l < kPackLanes; ++l) w[l] = wrapAngle(a[l]);
    return w;
  }
  Pack r = select(b >= kTwoPi, b - kTwoPi, select(b <= -kTwoPi, b + kTwoPi, b));
  r = select(r <= 0.0, r + kTwoPi, r);
  return select(inside, a, r - kPi);
}

// Wraps an angle that is at most one turn outside (-pi, pi] back into it
// (what one integration step can do to a wrapped yaw).
template <typename T>
AUV_LANE_INLINE T wrapOnce(T a) {
  constexpr double kPiD = 3.14159265358979323846;
  constexpr double kTwoPiD = 2.0 * kPiD;
  const T up = select(a <= -kPiD, a + kTwoPiD, a);
  return select(up > kPiD, up - kTwoPiD, up);
}

}  // namespace auv
