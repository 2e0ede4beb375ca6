#include "auv_dynamics_cpp/lanes.hpp"

namespace auv {

void VehicleLanes::resize(std::size_t n) {
  for (auto* f :
       {&u, &v, &r, &x, &y, &yaw, &thrust, &rudder, &depth, &thrust_cmd, &rudder_cmd, &depth_cmd, &energy, &live})
    f->assign(n, 0.0);
}

namespace {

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

// Compiled for AVX2 and for the baseline instruction set; the loader picks
// the clone for the CPU. Both give the same bits (no fused multiply-add).
__attribute__((target_clones("avx2", "default"))) void stepLanes(const RemusModel& model, const EnergyParams& ep,
                                                                 double dt, VehicleLanes& L, std::size_t begin,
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
