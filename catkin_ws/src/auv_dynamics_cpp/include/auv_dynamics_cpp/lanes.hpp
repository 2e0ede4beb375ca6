// Structure-of-arrays state of many vehicles (one "lane" each) and the
// physics step over a range of lanes.
//
// A Batch keeps the integrated state of every vehicle of every world in one
// VehicleLanes (world s, vehicle v at lane s * V + v); a World on its own
// keeps its vehicles in a VehicleLanes of its own. The physics step (RK4,
// kinematic depth, battery) runs over any lane range four lanes at a time
// and the rest one by one, with the same arithmetic (lane_math.hpp), so a
// vehicle's result does not depend on which range, thread or pack it was in.
// Everything that couples vehicles (collisions, sonar, coverage, strikes)
// and the controllers stay per world (World).
#pragma once

#include <cstddef>
#include <vector>

#include "auv_dynamics_cpp/remus_model.hpp"

namespace auv {

struct VehicleLanes {
  // Integrated state (see RemusState).
  std::vector<double> u, v, r, x, y, yaw, thrust, rudder, depth;
  // Actuator commands from the controllers (before the lag), depth set-point.
  std::vector<double> thrust_cmd, rudder_cmd, depth_cmd;
  std::vector<double> energy;  // fraction of battery left
  std::vector<double> live;    // 1 while the vehicle is alive, else 0

  explicit VehicleLanes(std::size_t n = 0) { resize(n); }
  void resize(std::size_t n);
  std::size_t size() const { return u.size(); }
};

// Battery model constants of the step.
struct EnergyParams {
  double hotel_power = 0.0;     // W
  double inv_efficiency = 1.0;  // 1 / propulsion efficiency
  double inv_capacity = 0.0;    // 1 / J
};

// Advances lanes [begin, end) by one physics step of length dt: RK4 of the
// dynamics with the actuator commands held, kinematic depth, battery drain
// (hotel power plus |thrust u| / efficiency, while charge is left). Lanes
// whose vehicle is not alive are left as they are.
void stepLanes(const RemusModel& model, const EnergyParams& energy, double dt, VehicleLanes& lanes, std::size_t begin,
               std::size_t end);

}  // namespace auv
