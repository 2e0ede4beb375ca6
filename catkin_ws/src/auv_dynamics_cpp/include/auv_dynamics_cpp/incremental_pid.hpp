// Incremental (velocity-form) PID:
//   du_k = Kp (e_k - e_{k-1}) + Ki e_k + Kd (e_k - 2 e_{k-1} + e_{k-2})
//   u_k  = sat(u_{k-1} + du_k)
// The saturated output is what is stored, which is the anti-windup: the
// integral action cannot push the stored output past the limits. For an
// angular error (heading) the error and its first differences are wrapped to
// (-pi, pi], so a set-point or a measurement crossing +-pi causes no kick.
// The gains are per controller sample; the sample period is chosen by the
// caller (see World / ControlParams).
//
// The update is written once (pidUpdate) for one controller (double) or four
// (Pack, lane_math.hpp) with the same bits per lane: IncrementalPid holds one
// controller's state, the world's controllers keep theirs in lanes
// (lanes.hpp) and are updated four at a time.
#pragma once

#include "auv_dynamics_cpp/angles.hpp"
#include "auv_dynamics_cpp/lane_math.hpp"

namespace auv {

struct PidGains {
  double kp = 0.0, ki = 0.0, kd = 0.0;
};

// Gains, output limits and the kind of error of a set of controllers.
struct PidParams {
  PidGains gains;
  double out_min = -1.0, out_max = 1.0;
  bool angular = false;
};

// One update of controllers with state (e1, e2: the previous two errors,
// out: the stored output, primed: 1 once a sample has been taken, else 0)
// for the error `error`; returns the new output.
template <typename T>
AUV_LANE_INLINE T pidUpdate(const PidParams& p, T& e1, T& e2, T& out, T& primed, T error) {
  const T e = p.angular ? wrapLane(error) : error;
  // First sample: no history, so no derivative or proportional kick.
  const auto first = primed == 0.0;
  const T h1 = select(first, e, e1), h2 = select(first, e, e2);
  T d1 = e - h1;
  T d0 = h1 - h2;
  if (p.angular) {
    d1 = wrapLane(d1);
    d0 = wrapLane(d0);
  }
  out = clampLane(out + p.gains.kp * d1 + p.gains.ki * e + p.gains.kd * (d1 - d0), p.out_min, p.out_max);
  e2 = h1;
  e1 = e;
  primed = T{} + 1.0;
  return out;
}

class IncrementalPid {
 public:
  IncrementalPid() = default;
  IncrementalPid(const PidGains& g, double out_min, double out_max, bool angular) {
    p_.gains = g;
    p_.out_min = out_min;
    p_.out_max = out_max;
    p_.angular = angular;
  }

  // Clears the error history and sets the stored output (e.g. to the current
  // actuator value so that taking over control causes no jump).
  void reset(double output = 0.0) {
    e1_ = e2_ = 0.0;
    primed_ = 0.0;
    u_ = clampLane(output, p_.out_min, p_.out_max);
  }

  double update(double error) { return pidUpdate(p_, e1_, e2_, u_, primed_, error); }

  double output() const { return u_; }
  const PidGains& gains() const { return p_.gains; }

 private:
  PidParams p_;
  double e1_ = 0.0, e2_ = 0.0, u_ = 0.0, primed_ = 0.0;
};

}  // namespace auv
