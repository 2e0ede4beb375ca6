// Incremental (velocity-form) PID:
//   du_k = Kp (e_k - e_{k-1}) + Ki e_k + Kd (e_k - 2 e_{k-1} + e_{k-2})
//   u_k  = sat(u_{k-1} + du_k)
// The saturated output is what is stored, which is the anti-windup: the
// integral action cannot push the stored output past the limits. For an
// angular error (heading) the error and its first differences are wrapped to
// (-pi, pi], so a set-point or a measurement crossing +-pi causes no kick.
// The gains are per controller sample; the sample period is chosen by the
// caller (see World / ControlParams).
#pragma once

#include <algorithm>

#include "auv_dynamics_cpp/angles.hpp"

namespace auv {

struct PidGains {
  double kp = 0.0, ki = 0.0, kd = 0.0;
};

class IncrementalPid {
 public:
  IncrementalPid() = default;
  IncrementalPid(const PidGains& g, double out_min, double out_max, bool angular)
      : g_(g), out_min_(out_min), out_max_(out_max), angular_(angular) {}

  // Clears the error history and sets the stored output (e.g. to the current
  // actuator value so that taking over control causes no jump).
  void reset(double output = 0.0) {
    e1_ = e2_ = 0.0;
    primed_ = false;
    u_ = clamp(output);
  }

  double update(double error) {
    double e = angular_ ? wrapAngle(error) : error;
    if (!primed_) {  // first sample: no history, no derivative or proportional kick
      e1_ = e2_ = e;
      primed_ = true;
    }
    double d1 = e - e1_;
    double d0 = e1_ - e2_;
    if (angular_) {
      d1 = wrapAngle(d1);
      d0 = wrapAngle(d0);
    }
    u_ = clamp(u_ + g_.kp * d1 + g_.ki * e + g_.kd * (d1 - d0));
    e2_ = e1_;
    e1_ = e;
    return u_;
  }

  double output() const { return u_; }
  const PidGains& gains() const { return g_; }

 private:
  double clamp(double v) const { return std::min(std::max(v, out_min_), out_max_); }
  PidGains g_;
  double out_min_ = -1.0, out_max_ = 1.0;
  bool angular_ = false;
  double e1_ = 0.0, e2_ = 0.0, u_ = 0.0;
  bool primed_ = false;
};

}  // namespace auv
