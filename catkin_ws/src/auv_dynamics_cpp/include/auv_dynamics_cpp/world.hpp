// One simulated world: the vehicles of a scenario with their controllers,
// sonar, engagement, collisions, out-of-bounds checks and per-team coverage.
// ROS-free; the ROS node steps one World, the batch module steps many.
//
// The vehicles' integrated state and their controllers live in a structure
// of arrays (lanes.hpp): the world's own, or a range of a Batch's lanes
// shared by all its worlds so that the controllers and the physics run over
// every vehicle of every world in one loop. vehicle(i) assembles a
// VehicleState snapshot from the lanes.
//
// Order of one physics step (length dt):
//   1. command hold: a command older than control.command_timeout (sim time)
//      is replaced by speed 0 (heading and depth kept);
//   2. controllers, each at its own period: speed loop (thrust) and heading
//      loop (rudder), incremental PIDs with the paper's gains (controlLanes);
//   3. RK4 step of every live vehicle's dynamics, kinematic depth, energy
//      (stepLanes);
//   4. collisions (obstacles, other vehicles) and out-of-bounds, every step;
//   5. sonar update and coverage update, each at its own period.
// Collisions and sonar take their candidates from neighbour lists: the
// obstacles within each vehicle's contact band, the vehicle pairs within
// contact reach and each observer's sonar targets within range, all plus a
// 20 m margin, found by sweep and prune over the vehicles sorted by x (not
// by testing every pair) and rebuilt once a vehicle has moved half the
// margin (|dx| + |dy|, checked every step). Until then nothing off the
// lists can come within reach, so the lists give exactly the contacts and
// sonar targets a test of every pair would, in the same order.
// Time is step_count * dt, so worlds stepped with the same seed and commands
// are bit-identical.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "auv_dynamics_cpp/coverage.hpp"
#include "auv_dynamics_cpp/incremental_pid.hpp"
#include "auv_dynamics_cpp/lanes.hpp"
#include "auv_dynamics_cpp/remus_model.hpp"
#include "auv_dynamics_cpp/rng.hpp"
#include "auv_dynamics_cpp/scenario.hpp"
#include "auv_dynamics_cpp/sonar.hpp"

namespace auv {

enum EventType : std::uint8_t {
  kCollision = 0,       // vehicle touched an obstacle (other_obstacle) or a vehicle (other_vehicle)
  kOutOfBounds = 1,     // vehicle left the area
  kDetection = 2,       // vehicle acquired a sonar contact
  kClassification = 3,  // contact classified; value = contact kind
  kStrike = 4,          // vehicle struck other_vehicle; value = 1 hit, 0 miss
  kHit = 5,             // vehicle was hit by other_vehicle; value = survival after the hit
  kDestroyed = 6,       // vehicle disabled (survival below destroy_below); other_vehicle = striker
};

struct Event {
  double time = 0.0;
  std::uint8_t type = 0;
  std::int32_t vehicle = -1;
  std::int32_t other_vehicle = -1;
  std::int32_t other_obstacle = -1;
  double x = 0.0, y = 0.0;  // where vehicle was
  double value = 0.0;
};

enum StrikeResult : int {
  kStrikeMiss = 0,
  kStrikeHit = 1,
  kStrikeDestroyed = 2,  // hit, and the target was disabled
  kStrikeShooterDisabled = -1,
  kStrikeNoCapacity = -2,
  kStrikeReloading = -3,
  kStrikeOutOfRange = -4,
  kStrikeInvalidTarget = -5,  // bad index, itself, same team, or target already disabled
};

// Snapshot of one vehicle (World::vehicle).
struct VehicleState {
  RemusState dyn;
  bool alive = true;
  double survival = 1.0;
  int capacity = 0;
  double energy = 1.0;  // fraction of battery left
  // Set-points in force (after the hold limit) and when they were set.
  double speed_cmd = 0.0, heading_cmd = 0.0, depth_cmd = 0.0;
  double cmd_time = 0.0;
  bool cmd_stale = false;  // the hold limit expired: speed set-point forced to 0
  // Actuator commands from the controllers (before the lag).
  double thrust_cmd = 0.0, rudder_cmd = 0.0;
  // Safety bookkeeping.
  int collisions = 0;
  int out_of_bounds = 0;  // number of exits from the area
  bool outside = false;   // currently outside the area
  int touching_obstacle = -1, touching_vehicle = -1;
  double last_strike_time = -1e300;
  int strikes_made = 0;
};

struct WorldOptions {
  double dt = 0.0;                 // physics step; <= 0 uses the scenario's dt
  bool sensors = true;             // sonar updates (contacts, detection events)
  bool coverage = true;            // coverage grid updates
  std::size_t max_events = 65536;  // events kept between two drains; more are counted as dropped
};

class World {
 public:
  // A world with lanes of its own.
  World(std::shared_ptr<const Scenario> scenario, std::uint64_t seed, const WorldOptions& opt = WorldOptions());
  // A world whose vehicles are lanes [offset, offset + V) of `lanes` (owned
  // by the caller, who keeps it alive and at the same address) and, given
  // a store, whose coverage grids are grids [first_grid, first_grid + T) of
  // it (kept alive by the caller too).
  World(std::shared_ptr<const Scenario> scenario, std::uint64_t seed, const WorldOptions& opt, VehicleLanes& lanes,
        std::size_t offset, CoverageStore* store = nullptr, std::size_t first_grid = 0);

  // Restarts the scenario: new random initial conditions from `seed`, time 0,
  // events, contacts and coverage cleared.
  void reset(std::uint64_t seed);

  // Sets vehicle i's set-points (speed m/s clamped to [0, max_speed], heading
  // rad, depth m clamped to [0, vehicle.max_depth]; a NaN part, or an infinite
  // heading, keeps the previous one) and stamps them with the current sim time.
  void setCommand(int i, double speed, double heading, double depth);

  // Advances n physics steps.
  void step(int n = 1);
  // One physics step in three parts, for a Batch that runs the middle one
  // over many worlds at once: beginStep() (command hold, controllers), the
  // physics of this world's lanes (stepLanes), endStep() (time, collisions,
  // out-of-bounds, sonar, coverage). beginStep() is holdStep() and then
  // the controllers (controlLanes with control(), speedDue(), headingDue()
  // over this world's lanes), which a Batch also runs over many worlds.
  void beginStep();
  void holdStep();
  void endStep();
  const LaneControl& control() const { return control_; }
  bool speedDue() const { return steps_ % speed_every_ == 0; }
  bool headingDue() const { return steps_ % heading_every_ == 0; }

  // Vehicle `shooter` strikes vehicle `target` now. See StrikeResult.
  int strike(int shooter, int target);
  // Vehicle i is lost (a failure, not a strike): disabled as a destroyed vehicle is, with a
  // kDestroyed event whose other_vehicle is -1. Returns false if i is no live vehicle.
  bool lose(int i);

  // Writes up to max_n contacts of vehicle i (nearest first) into out and
  // returns how many were written.
  int contacts(int i, Contact* out, int max_n) const;
  // Total contacts currently held by vehicle i.
  int contactCount(int i) const;

  // True if i and j are both alive and within comms range.
  bool commsLink(int i, int j) const;

  const std::vector<Event>& events() const { return events_; }
  void clearEvents() {
    events_.clear();
    dropped_events_ = 0;
  }
  std::size_t droppedEvents() const { return dropped_events_; }

  const Scenario& scenario() const { return *sc_; }
  std::shared_ptr<const Scenario> scenarioPtr() const { return sc_; }
  VehicleState vehicle(int i) const;
  std::vector<VehicleState> vehicles() const;
  bool alive(int i) const { return L_->live[off_ + i] != 0.0; }
  // Parts of vehicle(i) that are not in the lanes, one at a time (for a
  // read-out that takes the rest straight from the lanes).
  double survival(int i) const { return book_[i].survival; }
  int capacity(int i) const { return book_[i].capacity; }
  bool commandStale(int i) const { return book_[i].cmd_stale; }
  int collisions(int i) const { return book_[i].collisions; }
  int outOfBounds(int i) const { return book_[i].out_of_bounds; }
  bool outside(int i) const { return book_[i].outside; }
  const std::vector<ObstacleSpec>& obstacles() const { return obs_; }
  const CoverageGrid& coverage(int team) const { return cov_[team]; }
  int teamCount() const { return static_cast<int>(sc_->teams.size()); }
  int vehicleCount() const { return nv_; }
  double time() const { return static_cast<double>(steps_) * dt_; }
  std::int64_t stepCount() const { return steps_; }
  double dt() const { return dt_; }
  std::uint64_t seed() const { return seed_; }
  const RemusModel& model() const { return model_; }
  const EnergyParams& energyParams() const { return energy_; }
  const WorldOptions& options() const { return opt_; }
  // This world's lanes: vehicle i is lane laneOffset() + i of lanes().
  const VehicleLanes& lanes() const { return *L_; }
  std::size_t laneOffset() const { return off_; }
  // Effective periods (whole numbers of steps).
  double speedPeriod() const { return speed_every_ * dt_; }
  double headingPeriod() const { return heading_every_ * dt_; }
  double sensorPeriod() const { return sensor_every_ * dt_; }
  double coveragePeriod() const { return coverage_every_ * dt_; }

 private:
  // What a vehicle has besides its lanes: hold timer, safety and
  // engagement bookkeeping.
  struct Book {
    double survival = 1.0;
    int capacity = 0;
    double cmd_time = 0.0;
    bool cmd_stale = false;
    int collisions = 0;
    int out_of_bounds = 0;
    bool outside = false;
    int touching_obstacle = -1, touching_vehicle = -1;
    double last_strike_time = -1e300;
    int strikes_made = 0;
  };

  void init(const WorldOptions& opt, std::uint64_t seed, CoverageStore* store, std::size_t first_grid);
  void pushEvent(std::uint8_t type, int vehicle, int other_vehicle, int other_obstacle, double value);
  void safetyStep();
  void vehicleContacts();
  void sortByX();
  void ensureNeighbours();
  void buildNeighbours();
  void sonarStep();
  void coverageStep();
  void disable(int i);
  double& X(int i) { return L_->x[off_ + i]; }
  double& Y(int i) { return L_->y[off_ + i]; }
  double X(int i) const { return L_->x[off_ + i]; }
  double Y(int i) const { return L_->y[off_ + i]; }

  std::shared_ptr<const Scenario> sc_;
  WorldOptions opt_;
  double dt_ = 0.02;
  RemusModel model_;
  EnergyParams energy_;
  Rng rng_;
  std::uint64_t seed_ = 0;
  std::int64_t steps_ = 0;
  int nv_ = 0;
  int speed_every_ = 1, heading_every_ = 1, sensor_every_ = 1, coverage_every_ = 1;
  double p_detect_update_ = 0.0;
  int dwell_updates_ = 0;

  std::unique_ptr<VehicleLanes> own_lanes_;  // null when the lanes are a Batch's
  VehicleLanes* L_ = nullptr;
  std::size_t off_ = 0;
  std::vector<Book> book_;
  double oldest_cmd_time_ = 0.0;  // <= every live, fresh vehicle's cmd_time
  LaneControl control_;
  std::vector<ObstacleSpec> obs_;
  SonarTracker sonar_;
  std::vector<CoverageGrid> cov_;
  std::vector<double> cov_prev_;  // per vehicle: x, y and the swath half-vector at the previous coverage update
  // Neighbour lists (see buildNeighbours): the obstacles and vehicle pairs
  // that may touch and each observer's sonar targets that may be in range,
  // valid while no vehicle has moved more than neighbour_slack_ from its
  // anchor.
  bool neighbours_valid_ = false;
  std::int64_t checked_step_ = -1;  // the step whose positions the lists were last checked against
  double neighbour_slack_ = 0.0;
  std::vector<double> anchor_;                      // x of every vehicle when the lists were built, then y
  std::vector<int> near_obstacle_;                  // vehicles with obstacles on their list, ascending
  std::vector<std::int32_t> obstacle_from_;         // vehicle i's obstacles: obstacle_targets_[from[i] .. from[i + 1])
  std::vector<std::int32_t> obstacle_targets_;      // ascending
  std::vector<std::pair<int, int>> contact_pairs_;  // (i, j), i < j, ascending
  std::vector<std::int32_t> sonar_from_;            // observer i's targets: sonar_targets_[from[i] .. from[i + 1])
  std::vector<std::int32_t> sonar_targets_;         // ascending: vehicles j, then nv_ + obstacle k
  std::vector<int> by_x_;                           // vehicle indices sorted by x (sweep and prune)
  std::vector<int> rank_;                           // position of each vehicle in by_x_
  std::vector<int> team_of_;                        // team index of each vehicle
  std::vector<std::uint64_t> in_range_;             // scratch: bit set of the targets in range of one observer
  std::vector<int> flagged_;                        // scratch: vehicles a safety check must look at
  std::vector<std::int32_t> swept_cells_, swept_from_;  // scratch: cells swept this update, per vehicle
  std::vector<double> swath_sin_, swath_cos_;           // scratch: sine and cosine of each heading
  std::vector<std::pair<int, int>> near_;               // scratch: vehicle pairs near enough to touch
  std::vector<int> prev_touching_;                      // scratch: touching_vehicle before this step
  std::vector<Event> events_;
  std::size_t dropped_events_ = 0;
};

}  // namespace auv
