// Scenario: the one source of a world's parameters, read from YAML by the ROS
// node and by the Python batch module alike (which binds this struct as
// auv_world.Scenario, so no other copy of the schema exists). The format is
// documented field by field in scenarios/FORMAT.md. Parsing is strict:
// unknown, missing or ill-typed fields raise ScenarioError naming the file,
// the YAML line and the field path, e.g.
// "scenarios/x.yaml:41: teams.red.vehicles[2].start: expected 3 numbers".
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "auv_dynamics_cpp/incremental_pid.hpp"

namespace auv {

// A problem with a scenario: file, 1-based YAML line (0 when unknown), field
// path ("" for the whole file) and what is wrong. what() is
// "file:line: field.path: message", the wording of every located reader of
// the project.
class ScenarioError : public std::runtime_error {
 public:
  ScenarioError(const std::string& file, const std::string& path, const std::string& msg, int line = 0)
      : std::runtime_error(compose(file, path, msg, line)), file_(file), path_(path), reason_(msg), line_(line) {}
  const std::string& file() const { return file_; }
  const std::string& path() const { return path_; }
  const std::string& reason() const { return reason_; }
  int line() const { return line_; }
  // The same problem located at `line` (used where the line is known only later).
  ScenarioError at(int line) const { return ScenarioError(file_, path_, reason_, line); }

 private:
  static std::string compose(const std::string& f, const std::string& p, const std::string& m, int line) {
    std::string s = f.empty() ? std::string("<scenario>") : f;
    if (line > 0) s += ":" + std::to_string(line);
    if (!p.empty()) s += ": " + p;
    return s + ": " + m;
  }
  std::string file_, path_, reason_;
  int line_;
};

struct Area {
  double x_min = 0.0, x_max = 0.0, y_min = 0.0, y_max = 0.0;
  double width() const { return x_max - x_min; }
  double height() const { return y_max - y_min; }
  bool contains(double x, double y) const { return x >= x_min && x <= x_max && y >= y_min && y <= y_max; }
};

struct ObstacleSpec {
  double x = 0.0, y = 0.0, radius = 0.0;
};

struct SensorParams {
  double sonar_range = 150.0;         // m
  double detection_prob_per_s = 0.8;  // probability of acquiring an in-range contact per second
  double classification_dwell = 5.0;  // s a contact must be held before it is classified
  double swath_half_width = 50.0;     // m, each side of the track (coverage)
  double comms_range = 500.0;         // m, acoustic modem range
  double update_period = 0.1;         // s, sonar update period
  int max_contacts = 16;              // contacts reported per vehicle (nearest first)
};

struct EngagementParams {
  double strike_range = 30.0;    // m
  double hit_probability = 0.7;  // per strike
  int capacity = 2;              // strikes per vehicle (default for every vehicle)
  double damage = 0.5;           // a hit multiplies the target's survival by (1 - damage)
  double destroy_below = 0.3;    // survival below this disables the vehicle
  double reload_time = 2.0;      // s between two strikes of one vehicle
};

struct CoverageParams {
  double cell_size = 10.0;     // m
  double update_period = 0.2;  // s
  double revisit_time = 10.0;  // s: the same vehicle sweeping a cell again sooner adds no visit
};

struct ControlParams {
  PidGains speed_gains{15.0, 1.5, 1.2};    // thrust [N] per m/s of speed error
  PidGains heading_gains{20.0, 0.2, 0.8};  // rudder [rad] per rad of heading error
  double speed_period = 0.4;               // s, speed loop sample period
  double heading_period = 0.04;            // s, heading loop sample period
  double heading_rate_lead = 1.75;         // s, heading error uses yaw + lead * yaw rate
  double command_timeout = 1.0;            // s; <= 0 disables the hold limit
};

struct VehicleParams {
  double collision_radius = 1.0;           // m, vehicle hull radius for collisions
  double max_speed = 2.5;                  // m/s, speed set-points are clamped to [0, max_speed]
  double energy_capacity = 3.6e6;          // J (1 kWh)
  double hotel_power = 15.0;               // W
  double propulsion_efficiency = 0.5;      // propulsive power = |thrust * u| / efficiency
  double thrust_min = -5.0;                // N
  double thrust_max = 12.0;                // N
  double rudder_max = 0.3490658503988659;  // rad (20 deg)
  double actuator_tau = 1.0;               // s
  double max_depth_rate = 0.5;             // m/s
  double max_depth = 100.0;                // m; depth set-points are clamped to [0, max_depth]
};

struct RandomizeParams {
  double position_sigma = 0.0;        // m, Gaussian jitter of start x and y
  double yaw_sigma = 0.0;             // rad, Gaussian jitter of start yaw
  double speed_sigma = 0.0;           // m/s, Gaussian jitter of the initial speed (clamped >= 0)
  double obstacle_sigma = 0.0;        // m, Gaussian jitter of obstacle centres
  std::string uniform_start_team;     // this team's starts drawn uniformly in the area ("" none)
  double uniform_start_margin = 0.0;  // m, inset of the area box uniform starts are drawn in
  bool uniform_obstacles = false;     // obstacle centres drawn uniformly in the area
};

struct VehicleSpec {
  int index = 0;     // position in Scenario::vehicles
  std::string name;  // <team>_<k>
  std::string team;
  int team_index = 0;  // index into Scenario::teams
  int index_in_team = 0;
  double x = 0.0, y = 0.0, yaw = 0.0;  // start pose (ENU, rad)
  std::string role = "auv";
  double L = 1.0;          // cooperation / antagonism value (paper Eq. 2)
  double speed = 0.0;      // initial speed and speed set-point, m/s
  double max_speed = 2.5;  // m/s
  int capacity = 2;        // strikes
  double survival = 1.0;   // initial survival probability
  double depth = 0.0;      // initial depth and depth set-point, m
  double energy = 1.0;     // initial battery fraction
};

struct Scenario {
  std::string file;  // path it was read from (for messages)
  std::string name;
  std::string description;
  std::uint64_t seed = 0;
  double time_budget = 600.0;  // s
  double dt = 0.02;            // s, physics step
  Area area;
  std::vector<ObstacleSpec> obstacles;
  SensorParams sensors;
  EngagementParams engagement;
  CoverageParams coverage;
  ControlParams control;
  VehicleParams vehicle;
  RandomizeParams randomize;
  std::vector<std::string> teams;     // in file order
  std::vector<VehicleSpec> vehicles;  // team by team, in file order

  int teamIndex(const std::string& team) const;     // -1 if unknown
  int vehicleIndex(const std::string& name) const;  // -1 if unknown
};

// Reads and validates a scenario file. Throws ScenarioError.
Scenario loadScenario(const std::string& path);
// Same, from YAML text; `label` names the source in messages.
Scenario parseScenario(const std::string& yaml_text, const std::string& label);

// Range of the physics step (the file's dt, or a world's own).
constexpr double kMinDt = 1e-4;  // s
constexpr double kMaxDt = 1.0;   // s
// Longest distance a vehicle at top speed may travel in one physics step (stable RK4).
constexpr double kMaxStepTravel = 0.8;  // m
// A periodic task runs at most every this many steps (far inside int).
constexpr int kMaxStepsPerPeriod = 100000000;

// Checks that a world with physics step dt can run the scenario: dt in
// [kMinDt, kMaxDt]; each period either <= dt (then it runs every step) or a
// whole multiple of dt of at most kMaxStepsPerPeriod steps; the actuator lag
// at least dt / 2 and dt x top speed (from vehicle.thrust_max) at most
// kMaxStepTravel (stable RK4). The sonar and coverage periods are only
// checked when those are on. Throws ScenarioError naming the offending field.
void checkPeriods(const Scenario& s, double dt, bool sensors = true, bool coverage = true);

// Number of physics steps between two runs of a periodic task.
int stepsPerPeriod(double period, double dt);

}  // namespace auv
