// 3-DOF horizontal-plane REMUS 100 model (surge, sway, yaw) after Prestero
// (2001), "Verification of a six-degree of freedom simulation model for the
// REMUS autonomous underwater vehicle", MIT/WHOI, Tables A.3/A.4, with the
// added mass in the mass matrix, quadratic cross-flow damping, the combined
// lift/added-mass cross terms and the fin terms. The centre of gravity is on
// the centre of buoyancy in the horizontal plane (x_g = y_g = 0).
//
// Frames: world ENU (x east, y north, yaw counter-clockwise from +x); body
// x forward, y to port, r counter-clockwise. The coefficients keep their
// published values: the horizontal-plane equations are invariant under the
// change from Prestero's starboard/clockwise convention when the rudder angle
// keeps Prestero's meaning, so a positive rudder angle gives a NEGATIVE yaw
// rate (N_uudr < 0). The heading controller owns that sign.
//
// Actuators: propeller thrust and rudder angle follow their commands through
// a first-order lag (time constant actuator_tau). Depth is kinematic: it moves
// toward its set-point at no more than max_depth_rate.
//
// Integration: classical fixed-step RK4 over (u, v, r, x, y, yaw, thrust,
// rudder); the commands are held constant over a step. The step is written
// once for one vehicle or a pack of four (lane_math.hpp); the batch runs it
// over a structure of arrays (lanes.hpp).
#pragma once

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "auv_dynamics_cpp/angles.hpp"
#include "auv_dynamics_cpp/lane_math.hpp"

namespace auv {

struct RemusParams {
  // Rigid body.
  double m = 30.48;   // kg
  double Izz = 3.45;  // kg m^2
  // Added mass.
  double Xudot = -0.93;  // kg
  double Yvdot = -35.5;  // kg
  double Yrdot = 1.93;   // kg m / rad
  double Nvdot = 1.93;   // kg m
  double Nrdot = -4.88;  // kg m^2 / rad
  // Quadratic (cross-flow) damping.
  double Xuu = -1.62;   // kg / m
  double Yvv = -131.0;  // kg / m  (Prestero's table prints -1310; -131 is used)
  double Yrr = 0.632;   // kg m / rad^2
  double Nvv = -3.18;   // kg
  double Nrr = -94.0;   // kg m^2 / rad^2
  // Added-mass cross terms, body lift, Munk moment and fin lift (combined).
  double Xvr = 35.5;   // kg / rad
  double Xrr = -1.93;  // kg m / rad
  double Yur = 5.22;   // kg / rad
  double Yuv = -28.6;  // kg / m
  double Nur = -2.0;   // kg m / rad
  double Nuv = -24.0;  // kg
  // Rudder.
  double Yuudr = 9.64;   // kg / (m rad)
  double Nuudr = -6.15;  // kg / rad
  // Actuator limits and lag.
  double thrust_min = -5.0;                // N
  double thrust_max = 12.0;                // N
  double rudder_max = 20.0 * kPi / 180.0;  // rad
  double actuator_tau = 1.0;               // s, first-order lag of thrust and rudder
  double max_depth_rate = 0.5;             // m/s
};

// Dynamic state of one vehicle. thrust and rudder are the ACTUAL actuator
// outputs (after the lag), not the commands.
struct RemusState {
  double u = 0.0, v = 0.0, r = 0.0;    // m/s, m/s, rad/s (body)
  double x = 0.0, y = 0.0, yaw = 0.0;  // m, m, rad (ENU)
  double thrust = 0.0;                 // N
  double rudder = 0.0;                 // rad
  double depth = 0.0;                  // m, positive down
};

class RemusModel {
 public:
  explicit RemusModel(const RemusParams& p = RemusParams()) { setParams(p); }

  void setParams(const RemusParams& p) {
    p_ = p;
    // Rigid-body plus added mass, surge/sway/yaw (x_g = y_g = 0).
    Eigen::Matrix3d M;
    M << p.m - p.Xudot, 0.0, 0.0, 0.0, p.m - p.Yvdot, -p.Yrdot, 0.0, -p.Nvdot, p.Izz - p.Nrdot;
    const Eigen::Matrix3d Mi = M.inverse();
    inv_m11_ = Mi(0, 0);
    i22_ = Mi(1, 1);
    i23_ = Mi(1, 2);
    i32_ = Mi(2, 1);
    i33_ = Mi(2, 2);
    inv_tau_ = 1.0 / p.actuator_tau;
    // Surge: (X_u|u| u|u| + (X_vr + m) v r + X_rr r^2 + T) / m11.
    cx_uu_ = p.Xuu * inv_m11_;
    cx_vr_ = (p.Xvr + p.m) * inv_m11_;
    cx_rr_ = p.Xrr * inv_m11_;
    cx_t_ = inv_m11_;
    // Sway force Y and yaw moment N on v|v|, r|r|, u r, u v, u^2 rudder
    // (the -m u r of Y in the u r term), then [dv; dr] = M^-1 [Y; N].
    const double Y[5] = {p.Yvv, p.Yrr, p.Yur - p.m, p.Yuv, p.Yuudr};
    const double N[5] = {p.Nvv, p.Nrr, p.Nur, p.Nuv, p.Nuudr};
    for (int k = 0; k < 5; ++k) {
      cy_[k] = i22_ * Y[k] + i23_ * N[k];
      cn_[k] = i32_ * Y[k] + i33_ * N[k];
    }
  }
  const RemusParams& params() const { return p_; }

  double clampThrust(double t) const { return std::min(std::max(t, p_.thrust_min), p_.thrust_max); }
  double clampRudder(double d) const { return std::min(std::max(d, -p_.rudder_max), p_.rudder_max); }

  // Time derivative of the 8 integrated states (u, v, r, x, y, yaw, thrust,
  // rudder), for one vehicle (T = double) or four (T = Pack): the same
  // operations in the same order, so every lane gets the same bits.
  template <typename T>
  AUV_LANE_INLINE void derivative(const T* s, T thrust_cmd, T rudder_cmd, T* ds) const {
    const T u = s[0], v = s[1], r = s[2], yaw = s[5], th = s[6], dr = s[7];
    // The sway and yaw forces share five products; the inverse mass matrix
    // is folded into their coefficients (setParams).
    const T vv = v * absLane(v), rr = r * absLane(r), ur = u * r, uv = u * v, uud = (u * u) * dr;
    ds[0] = (cx_uu_ * (u * absLane(u)) + cx_vr_ * (v * r) + cx_rr_ * (r * r)) + cx_t_ * th;
    ds[1] = ((cy_[0] * vv + cy_[1] * rr) + (cy_[2] * ur + cy_[3] * uv)) + cy_[4] * uud;
    ds[2] = ((cn_[0] * vv + cn_[1] * rr) + (cn_[2] * ur + cn_[3] * uv)) + cn_[4] * uud;
    T sn, c;
    sinCos(yaw, sn, c);
    ds[3] = u * c - v * sn;
    ds[4] = u * sn + v * c;
    ds[5] = r;
    ds[6] = (thrust_cmd - th) * inv_tau_;
    ds[7] = (rudder_cmd - dr) * inv_tau_;
  }

  // One classical RK4 step of length dt of s = (u, v, r, x, y, yaw, thrust,
  // rudder) with the commands held; yaw is wrapped to (-pi, pi] afterwards.
  template <typename T>
  AUV_LANE_INLINE void rk4(T* s, T thrust_cmd, T rudder_cmd, double dt) const {
    T k1[8], k2[8], k3[8], k4[8], t[8];
    const double h2 = 0.5 * dt, h6 = dt / 6.0;
    derivative(s, thrust_cmd, rudder_cmd, k1);
    for (int i = 0; i < 8; ++i) t[i] = s[i] + h2 * k1[i];
    derivative(t, thrust_cmd, rudder_cmd, k2);
    for (int i = 0; i < 8; ++i) t[i] = s[i] + h2 * k2[i];
    derivative(t, thrust_cmd, rudder_cmd, k3);
    for (int i = 0; i < 8; ++i) t[i] = s[i] + dt * k3[i];
    derivative(t, thrust_cmd, rudder_cmd, k4);
    for (int i = 0; i < 8; ++i) s[i] += h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
    s[5] = wrapOnce(s[5]);
  }

  // Kinematic depth: moves toward depth_cmd by at most max_depth_rate * dt.
  template <typename T>
  AUV_LANE_INLINE T depthStep(T depth, T depth_cmd, double dt) const {
    const double lim = p_.max_depth_rate * dt;
    return depth + clampLane(depth_cmd - depth, -lim, lim);
  }

  // One step of one vehicle with the (already saturated) commands held.
  inline void step(RemusState& st, double thrust_cmd, double rudder_cmd, double depth_cmd, double dt) const {
    double s[8] = {st.u, st.v, st.r, st.x, st.y, st.yaw, st.thrust, st.rudder};
    rk4(s, thrust_cmd, rudder_cmd, dt);
    st.u = s[0];
    st.v = s[1];
    st.r = s[2];
    st.x = s[3];
    st.y = s[4];
    st.yaw = s[5];
    st.thrust = s[6];
    st.rudder = s[7];
    st.depth = depthStep(st.depth, depth_cmd, dt);
  }

 private:
  RemusParams p_;
  double inv_m11_ = 0, i22_ = 0, i23_ = 0, i32_ = 0, i33_ = 0, inv_tau_ = 1;
  double cx_uu_ = 0, cx_vr_ = 0, cx_rr_ = 0, cx_t_ = 0, cy_[5] = {}, cn_[5] = {};
};

}  // namespace auv
