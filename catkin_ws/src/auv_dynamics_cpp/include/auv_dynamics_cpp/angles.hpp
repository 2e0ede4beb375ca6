// Angle helpers shared by the model, the controllers and the sensors.
#pragma once

#include <cmath>

namespace auv {

constexpr double kPi = 3.14159265358979323846;
constexpr double kTwoPi = 2.0 * kPi;

inline double deg2rad(double d) { return d * kPi / 180.0; }
inline double rad2deg(double r) { return r * 180.0 / kPi; }

// Wraps an angle to (-pi, pi].
inline double wrapAngle(double a) {
  if (a > -kPi && a <= kPi) return a;
  a = std::fmod(a + kPi, kTwoPi);  // (-2pi, 2pi)
  if (a <= 0.0) a += kTwoPi;       // (0, 2pi]
  return a - kPi;
}

}  // namespace auv
