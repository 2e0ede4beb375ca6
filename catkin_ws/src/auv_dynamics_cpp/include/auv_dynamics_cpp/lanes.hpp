// Structure-of-arrays state of many vehicles (one "lane" each) and the
// physics step over a range of lanes.
//
// A Batch keeps the integrated state and the controllers of every vehicle
// of every world in one VehicleLanes (world s, vehicle v at lane s * V + v);
// a World on its own keeps its vehicles in a VehicleLanes of its own. The
// controllers (controlLanes) and the physics step (stepLanes: RK4, kinematic
// depth, battery) run over any lane range four lanes at a time and the rest
// one by one, with the same arithmetic (lane_math.hpp), so a vehicle's
// result does not depend on which range, thread or pack it was in.
// Everything that couples vehicles (collisions, sonar, coverage, strikes)
// stays per world (World).
#pragma once

#include <cstddef>
#include <vector>

#include "auv_dynamics_cpp/incremental_pid.hpp"
#include "auv_dynamics_cpp/remus_model.hpp"

namespace auv {

struct VehicleLanes {
  // Integrated state (see RemusState).
  std::vector<double> u, v, r, x, y, yaw, thrust, rudder, depth;
  // Actuator commands from the controllers (before the lag), depth set-point.
  std::vector<double> thrust_cmd, rudder_cmd, depth_cmd;
  std::vector<double> energy;  // fraction of battery left
  std::vector<double> live;    // 1 while the vehicle is alive, else 0
  // Set-points in force (after the hold limit).
  std::vector<double> speed_cmd, heading_cmd;
  // Speed (thrust) and heading (rudder) controllers: the state of pidUpdate.
  std::vector<double> speed_e1, speed_e2, speed_out, speed_primed;
  std::vector<double> heading_e1, heading_e2, heading_out, heading_primed;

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

// The controllers of a set of lanes: the speed loop sets thrust_cmd from
// the speed error, the heading loop rudder_cmd from the predicted heading
// error heading_cmd - yaw - heading_rate_lead * r (a positive error needs a
// positive yaw rate, which needs a NEGATIVE rudder angle: N_uudr < 0).
struct LaneControl {
  PidParams speed, heading;
  double heading_rate_lead = 0.0;
};

// Runs the loops that are due on lanes [begin, end): alive vehicles only;
// a vehicle with an empty battery gets thrust 0 and its speed loop is reset.
void controlLanes(const LaneControl& control, VehicleLanes& lanes, std::size_t begin, std::size_t end, bool speed_due,
                  bool heading_due);

// Advances lanes [begin, end) by one physics step of length dt: RK4 of the
// dynamics with the actuator commands held, kinematic depth, battery drain
// (hotel power plus |thrust u| / efficiency, while charge is left). Lanes
// whose vehicle is not alive are left as they are.
void stepLanes(const RemusModel& model, const EnergyParams& energy, double dt, VehicleLanes& lanes, std::size_t begin,
               std::size_t end);

}  // namespace auv
