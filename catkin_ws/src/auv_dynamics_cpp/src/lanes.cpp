#include "auv_dynamics_cpp/lanes.hpp"

namespace auv {

void VehicleLanes::resize(std::size_t n) {
  for (auto* f : {&u,          &v,          &r,           &x,
                  &y,          &yaw,        &thrust,      &rudder,
                  &depth,      &thrust_cmd, &rudder_cmd,  &depth_cmd,
                  &energy,     &live,       &speed_cmd,   &heading_cmd,
                  &speed_e1,   &speed_e2,   &speed_out,   &speed_primed,
                  &heading_e1, &heading_e2, &heading_out, &heading_primed})
    f->assign(n, 0.0);
}

namespace {

// The due loops of the lanes at p[0..], as stepOne below.
template <typename T, typename Load, typename Store>
AUV_LANE_INLINE void controlOne(const LaneControl& c, VehicleLanes& L, std::size_t i, bool speed_due, bool heading_due,
                                Load load, Store store) {
  const auto alive = load(&L.live[i]) != 0.0;
  if (speed_due) {
    const T e10 = load(&L.speed_e1[i]), e20 = load(&L.speed_e2[i]), out0 = load(&L.speed_out[i]),
            primed0 = load(&L.speed_primed[i]), thrust0 = load(&L.thrust_cmd[i]);
    T e1 = e10, e2 = e20, out = out0, primed = primed0;
    const T thrust = pidUpdate(c.speed, e1, e2, out, primed, load(&L.speed_cmd[i]) - load(&L.u[i]));
    // An empty battery: thrust 0, the loop reset to output 0.
    const auto empty = load(&L.energy[i]) <= 0.0;
    const T zero = T{} + 0.0;
    const T out_reset = T{} + clampLane(0.0, c.speed.out_min, c.speed.out_max);
    store(&L.speed_e1[i], select(alive, select(empty, zero, e1), e10));
    store(&L.speed_e2[i], select(alive, select(empty, zero, e2), e20));
    store(&L.speed_out[i], select(alive, select(empty, out_reset, out), out0));
    store(&L.speed_primed[i], select(alive, select(empty, zero, primed), primed0));
    store(&L.thrust_cmd[i], select(alive, select(empty, zero, thrust), thrust0));
  }
  if (heading_due) {
    const T e10 = load(&L.heading_e1[i]), e20 = load(&L.heading_e2[i]), out0 = load(&L.heading_out[i]),
            primed0 = load(&L.heading_primed[i]), rudder0 = load(&L.rudder_cmd[i]);
    T e1 = e10, e2 = e20, out = out0, primed = primed0;
    const T error = load(&L.heading_cmd[i]) - load(&L.yaw[i]) - c.heading_rate_lead * load(&L.r[i]);
    const T rudder = -pidUpdate(c.heading, e1, e2, out, primed, error);
    store(&L.heading_e1[i], select(alive, e1, e10));
    store(&L.heading_e2[i], select(alive, e2, e20));
    store(&L.heading_out[i], select(alive, out, out0));
    store(&L.heading_primed[i], select(alive, primed, primed0));
    store(&L.rudder_cmd[i], select(alive, rudder, rudder0));
  }
}

// One physics step of the lanes at p[0..]: T = double (one lane) or Pack
// (four). The loads and stores are the only part that differs.
template <typename T, typename Load, typename Store>
AUV_LANE_INLINE void stepOne(const RemusModel& model, const EnergyParams& ep, double dt, VehicleLanes& L, std::size_t i,
                             Load load, Store store) {
  T s[8] = {load(&L.u[i]), load(&L.v[i]),   load(&L.r[i]),      load(&L.x[i]),
            load(&L.y[i]), load(&L.yaw[i]), load(&L.thrust[i]), load(&L.rudder[i])};
  const T tc = load(&L.thrust_cmd[i]), rc = load(&L.rudder_cmd[i]);
  const T depth0 = load(&L.depth[i]), energy0 = load(&L.energy[i]);
  const auto alive = load(&L.live[i]) != 0.0;
  T old[8];
  for (int k = 0; k < 8; ++k) old[k] = s[k];
  model.rk4(s, tc, rc, dt);
  const T depth = model.depthStep(depth0, load(&L.depth_cmd[i]), dt);
  // Battery: drawn while charge is left, never below empty.
  const T power = ep.hotel_power + absLane(s[6] * s[0]) * ep.inv_efficiency;
  const T drained = energy0 - power * dt * ep.inv_capacity;
  const T energy = select(energy0 > 0.0, select(drained > 0.0, drained, T{} + 0.0), energy0);
  store(&L.u[i], select(alive, s[0], old[0]));
  store(&L.v[i], select(alive, s[1], old[1]));
  store(&L.r[i], select(alive, s[2], old[2]));
  store(&L.x[i], select(alive, s[3], old[3]));
  store(&L.y[i], select(alive, s[4], old[4]));
  store(&L.yaw[i], select(alive, s[5], old[5]));
  store(&L.thrust[i], select(alive, s[6], old[6]));
  store(&L.rudder[i], select(alive, s[7], old[7]));
  store(&L.depth[i], select(alive, depth, depth0));
  store(&L.energy[i], select(alive, energy, energy0));
}

}  // namespace

__attribute__((target_clones("arch=x86-64-v4", "avx2", "default"))) void controlLanes(
    const LaneControl& c, VehicleLanes& L, std::size_t begin, std::size_t end, bool speed_due, bool heading_due) {
  if (!speed_due && !heading_due) return;
  std::size_t i = begin;
  for (; i + kPackLanes <= end; i += kPackLanes)
    controlOne<Pack>(
        c, L, i, speed_due, heading_due, [](const double* p) __attribute__((always_inline)) { return loadPack(p); },
        [](double* p, Pack a) __attribute__((always_inline)) { storePack(p, a); });
  for (; i < end; ++i)
    controlOne<double>(
        c, L, i, speed_due, heading_due, [](const double* p) __attribute__((always_inline)) { return *p; },
        [](double* p, double a) __attribute__((always_inline)) { *p = a; });
}

// Compiled for AVX2 and for the baseline instruction set; the loader picks
// the clone for the CPU. Both give the same bits (no fused multiply-add).
__attribute__((target_clones("arch=x86-64-v4", "avx2", "default"))) void stepLanes(const RemusModel& model,
                                                                                   const EnergyParams& ep, double dt,
                                                                                   VehicleLanes& L, std::size_t begin,
                                                                                   std::size_t end) {
  std::size_t i = begin;
  for (; i + kPackLanes <= end; i += kPackLanes)
    stepOne<Pack>(
        model, ep, dt, L, i, [](const double* p) __attribute__((always_inline)) { return loadPack(p); },
        [](double* p, Pack a) __attribute__((always_inline)) { storePack(p, a); });
  for (; i < end; ++i)
    stepOne<double>(
        model, ep, dt, L, i, [](const double* p) __attribute__((always_inline)) { return *p; },
        [](double* p, double a) __attribute__((always_inline)) { *p = a; });
}

}  // namespace auv
