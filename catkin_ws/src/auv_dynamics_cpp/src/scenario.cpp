#include "auv_dynamics_cpp/scenario.hpp"

#include <yaml-cpp/depthguard.h>
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <map>
#include <set>
#include <sstream>

#include "auv_dynamics_cpp/remus_model.hpp"

namespace auv {
namespace {

std::string joinPath(const std::string& base, const std::string& key) { return base.empty() ? key : base + "." + key; }

std::string nodeKindName(const YAML::Node& n) {
  switch (n.Type()) {
    case YAML::NodeType::Null:
      return "null";
    case YAML::NodeType::Scalar:
      return "a scalar '" + n.Scalar() + "'";
    case YAML::NodeType::Sequence:
      return "a list";
    case YAML::NodeType::Map:
      return "a mapping";
    default:
      return "nothing";
  }
}

// 1-based line a node starts on; 0 for a node that is not in the file.
int lineOf(const YAML::Node& n) { return n.IsDefined() ? n.Mark().line + 1 : 0; }

// Field path -> YAML line of every field read so far, so that a check made
// after reading (cross-field rules, checkPeriods) can still name the line.
using Lines = std::map<std::string, int>;

// The line of `path`, or of the nearest enclosing field that is in the file
// (0 if none is: a default value the file does not write).
int locate(const Lines& lines, std::string path) {
  while (!path.empty()) {
    const auto it = lines.find(path);
    if (it != lines.end() && it->second > 0) return it->second;
    const std::size_t cut = path.find_last_of(".[");
    path = cut == std::string::npos ? std::string() : path.substr(0, cut);
  }
  return 0;
}

// Strict reader of one YAML mapping: every key must be consumed by a typed
// accessor, and finish() reports the first key nobody asked for. Every
// problem is located: the line of the field if it is written, else the line
// of the mapping that lacks it.
class MapReader {
 public:
  MapReader(const YAML::Node& node, std::string path, const std::string& file, Lines& lines, bool allow_null = false)
      : node_(node), path_(std::move(path)), file_(file), lines_(lines) {
    lines_[path_] = lineOf(node);
    if (allow_null && (!node || node.IsNull())) {
      empty_ = true;
      return;
    }
    if (!node.IsMap()) fail(path_, "expected a mapping, got " + nodeKindName(node));
    std::set<std::string> seen;
    for (const auto& kv : node) {
      const std::string k = kv.first.as<std::string>();
      if (!seen.insert(k).second) throw ScenarioError(file_, at(k), "duplicate field", lineOf(kv.first));
    }
  }

  // A problem with `path` (this mapping or one of its fields): at the field's
  // line, else at this mapping's.
  [[noreturn]] void fail(const std::string& path, const std::string& msg) const {
    const int line = locate(lines_, path);
    throw ScenarioError(file_, path, msg, line > 0 ? line : lineOf(node_));
  }
  std::string at(const std::string& key) const { return joinPath(path_, key); }

  bool has(const std::string& key) {
    const YAML::Node value = get(key);
    return value.IsDefined() && !value.IsNull();
  }

  YAML::Node get(const std::string& key) {
    allowed_.insert(key);
    if (empty_) return YAML::Node(YAML::NodeType::Undefined);
    YAML::Node value = node_[key];
    if (value.IsDefined()) lines_[at(key)] = lineOf(value);
    return value;
  }

  double number(const std::string& key, double def) { return has(key) ? toNumber(get(key), at(key)) : def; }
  double number(const std::string& key) {
    if (!has(key)) fail(at(key), "missing required field");
    return toNumber(get(key), at(key));
  }
  long long integer(const std::string& key, long long def) { return has(key) ? toInteger(get(key), at(key)) : def; }
  bool boolean(const std::string& key, bool def) {
    if (!has(key)) return def;
    const YAML::Node n = get(key);
    bool v = def;
    if (!n.IsScalar() || !YAML::convert<bool>::decode(n, v))
      fail(at(key), "expected true or false, got " + nodeKindName(n));
    return v;
  }
  std::string string(const std::string& key, const std::string& def) {
    if (!has(key)) return def;
    return toString(get(key), at(key));
  }
  std::string string(const std::string& key) {
    if (!has(key)) fail(at(key), "missing required field");
    return toString(get(key), at(key));
  }

  void finish() const {
    if (empty_) return;
    for (const auto& kv : node_) {
      const std::string k = kv.first.as<std::string>();
      if (!allowed_.count(k)) {
        std::string list;
        for (const auto& a : allowed_) list += (list.empty() ? "" : ", ") + a;
        throw ScenarioError(file_, at(k), "unknown field (allowed here: " + list + ")", lineOf(kv.first));
      }
    }
  }

  double toNumber(const YAML::Node& n, const std::string& path) const {
    double v = 0.0;
    if (!n.IsScalar() || !YAML::convert<double>::decode(n, v) || !std::isfinite(v))
      fail(path, "expected a number, got " + nodeKindName(n));
    return v;
  }
  long long toInteger(const YAML::Node& n, const std::string& path) const {
    long long v = 0;
    if (!n.IsScalar() || !YAML::convert<long long>::decode(n, v))
      fail(path, "expected an integer, got " + nodeKindName(n));
    return v;
  }
  std::string toString(const YAML::Node& n, const std::string& path) const {
    if (!n.IsScalar()) fail(path, "expected a string, got " + nodeKindName(n));
    return n.Scalar();
  }

  const std::string& path() const { return path_; }
  const std::string& file() const { return file_; }
  Lines& lines() const { return lines_; }

 private:
  YAML::Node node_;
  std::string path_;
  const std::string& file_;
  Lines& lines_;
  std::set<std::string> allowed_;
  bool empty_ = false;
};

// Every numeric field has a range (scenarios/FORMAT.md lists them): finite, and bounded so that
// no product or quotient the world computes from them (steps per period, cells, energy per step)
// can overflow, divide by zero or turn into NaN.
constexpr double kMaxCoordinate = 1e7;  // m, area corners, obstacle centres (10,000 km)
constexpr double kMaxLength = 1e6;      // m, ranges, radii, cell size, sigmas
constexpr double kMaxDuration = 1e6;    // s, time budget, dwell, reload, revisit, command timeout
constexpr double kMaxPeriod = 3600.0;   // s, sample and update periods
constexpr double kMaxGain = 1e6;        // PID gains
constexpr double kMaxSpeed = 100.0;     // m/s
constexpr std::size_t kMaxTeams = 16;
constexpr std::size_t kMaxObstacles = 10000;
constexpr std::size_t kMaxVehicles = 4096;

struct Range {
  double lo, hi;
  bool lo_open = false;  // (lo, hi] instead of [lo, hi]
};
constexpr Range kPositiveLength{0.0, kMaxLength, true};
constexpr Range kLength{0.0, kMaxLength};
constexpr Range kDuration{0.0, kMaxDuration};
constexpr Range kPeriod{0.0, kMaxPeriod, true};
constexpr Range kUnit{0.0, 1.0};

std::string fmt(double v) {
  std::ostringstream o;
  o << v;
  return o.str();
}

void requireIn(const MapReader& r, const std::string& key, double v, Range range) {
  const bool low_ok = range.lo_open ? v > range.lo : v >= range.lo;
  if (!(low_ok && v <= range.hi))
    r.fail(r.at(key), "must be in " + std::string(range.lo_open ? "(" : "[") + fmt(range.lo) + ", " + fmt(range.hi) +
                          "] (got " + fmt(v) + ")");
}
double ranged(MapReader& r, const std::string& key, double def, Range range) {
  const double v = r.number(key, def);
  requireIn(r, key, v, range);
  return v;
}
double rangedRequired(MapReader& r, const std::string& key, Range range) {
  const double v = r.number(key);
  requireIn(r, key, v, range);
  return v;
}
long long rangedInteger(MapReader& r, const std::string& key, long long def, long long lo, long long hi) {
  const long long v = r.integer(key, def);
  if (v < lo || v > hi)
    r.fail(r.at(key),
           "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "] (got " + std::to_string(v) + ")");
  return v;
}

PidGains readGains(MapReader& parent, const std::string& key, const PidGains& def) {
  if (!parent.has(key)) {
    parent.get(key);
    return def;
  }
  MapReader r(parent.get(key), parent.at(key), parent.file(), parent.lines());
  PidGains g;
  g.kp = ranged(r, "kp", def.kp, {0.0, kMaxGain});
  g.ki = ranged(r, "ki", def.ki, {0.0, kMaxGain});
  g.kd = ranged(r, "kd", def.kd, {0.0, kMaxGain});
  r.finish();
  return g;
}

bool validTeamName(const std::string& s) {
  if (s.empty() || !(s[0] >= 'a' && s[0] <= 'z')) return false;
  for (char c : s)
    if (!((c >= 'a' && c <= 'z') || (c >= '0' && c <= '9'))) return false;
  return true;
}

Scenario parseNode(const YAML::Node& root, const std::string& file) {
  Scenario s;
  s.file = file;
  if (!root || root.IsNull()) throw ScenarioError(file, "", "the file is empty", 1);
  Lines lines;
  MapReader top(root, "", file, lines);

  s.name = top.string("name");
  s.description = top.string("description", "");
  {
    const long long seed = top.integer("seed", 0);
    if (seed < 0) top.fail("seed", "must be >= 0");
    s.seed = static_cast<std::uint64_t>(seed);
  }
  s.time_budget = rangedRequired(top, "time_budget", {0.0, kMaxDuration, true});
  s.dt = ranged(top, "dt", 0.02, {kMinDt, kMaxDt});

  {  // area
    if (!top.has("area")) top.fail("area", "missing required field");
    MapReader r(top.get("area"), "area", file, lines);
    const Range coordinate{-kMaxCoordinate, kMaxCoordinate};
    s.area.x_min = rangedRequired(r, "x_min", coordinate);
    s.area.x_max = rangedRequired(r, "x_max", coordinate);
    s.area.y_min = rangedRequired(r, "y_min", coordinate);
    s.area.y_max = rangedRequired(r, "y_max", coordinate);
    r.finish();
    if (!(s.area.x_max > s.area.x_min)) r.fail("area.x_max", "must be greater than area.x_min");
    if (!(s.area.y_max > s.area.y_min)) r.fail("area.y_max", "must be greater than area.y_min");
  }

  if (top.has("obstacles")) {  // obstacles
    const YAML::Node list = top.get("obstacles");
    if (!list.IsSequence()) top.fail("obstacles", "expected a list, got " + nodeKindName(list));
    if (list.size() > kMaxObstacles) top.fail("obstacles", "more than " + std::to_string(kMaxObstacles) + " obstacles");
    for (std::size_t i = 0; i < list.size(); ++i) {
      const std::string p = "obstacles[" + std::to_string(i) + "]";
      MapReader r(list[i], p, file, lines);
      ObstacleSpec o;
      o.x = rangedRequired(r, "x", {-kMaxCoordinate, kMaxCoordinate});
      o.y = rangedRequired(r, "y", {-kMaxCoordinate, kMaxCoordinate});
      o.radius = rangedRequired(r, "radius", kPositiveLength);
      r.finish();
      s.obstacles.push_back(o);
    }
  } else {
    top.get("obstacles");
  }

  {  // sensors
    MapReader r(top.get("sensors"), "sensors", file, lines, true);
    auto& p = s.sensors;
    p.sonar_range = ranged(r, "sonar_range", p.sonar_range, kLength);
    p.detection_prob_per_s = ranged(r, "detection_prob_per_s", p.detection_prob_per_s, kUnit);
    p.classification_dwell = ranged(r, "classification_dwell", p.classification_dwell, kDuration);
    p.swath_half_width = ranged(r, "swath_half_width", p.swath_half_width, kLength);
    p.comms_range = ranged(r, "comms_range", p.comms_range, {0.0, 2.0 * kMaxCoordinate});
    p.update_period = ranged(r, "update_period", p.update_period, kPeriod);
    p.max_contacts = static_cast<int>(rangedInteger(r, "max_contacts", p.max_contacts, 1, 1024));
    r.finish();
  }

  {  // engagement
    MapReader r(top.get("engagement"), "engagement", file, lines, true);
    auto& p = s.engagement;
    p.strike_range = ranged(r, "strike_range", p.strike_range, kLength);
    p.hit_probability = ranged(r, "hit_probability", p.hit_probability, kUnit);
    p.capacity = static_cast<int>(rangedInteger(r, "capacity", p.capacity, 0, 1000000));
    p.damage = ranged(r, "damage", p.damage, kUnit);
    p.destroy_below = ranged(r, "destroy_below", p.destroy_below, kUnit);
    p.reload_time = ranged(r, "reload_time", p.reload_time, kDuration);
    r.finish();
  }

  {  // coverage
    MapReader r(top.get("coverage"), "coverage", file, lines, true);
    auto& p = s.coverage;
    p.cell_size = ranged(r, "cell_size", p.cell_size, kPositiveLength);
    p.update_period = ranged(r, "update_period", p.update_period, kPeriod);
    p.revisit_time = ranged(r, "revisit_time", p.revisit_time, kDuration);
    r.finish();
    const double nx = std::ceil((s.area.x_max - s.area.x_min) / p.cell_size);
    const double ny = std::ceil((s.area.y_max - s.area.y_min) / p.cell_size);
    if (nx * ny > 4.0e6) r.fail(r.at("cell_size"), "gives more than 4 million cells over the area");
  }

  {  // control
    MapReader r(top.get("control"), "control", file, lines, true);
    auto& p = s.control;
    p.speed_gains = readGains(r, "speed_gains", p.speed_gains);
    p.heading_gains = readGains(r, "heading_gains", p.heading_gains);
    p.speed_period = ranged(r, "speed_period", p.speed_period, kPeriod);
    p.heading_period = ranged(r, "heading_period", p.heading_period, kPeriod);
    p.heading_rate_lead = ranged(r, "heading_rate_lead", p.heading_rate_lead, {0.0, 100.0});
    p.command_timeout = ranged(r, "command_timeout", p.command_timeout, {-kMaxDuration, kMaxDuration});
    r.finish();
  }

  {  // vehicle
    MapReader r(top.get("vehicle"), "vehicle", file, lines, true);
    auto& p = s.vehicle;
    p.collision_radius = ranged(r, "collision_radius", p.collision_radius, {0.0, 1000.0});
    p.max_speed = ranged(r, "max_speed", p.max_speed, {0.0, kMaxSpeed, true});
    p.energy_capacity = ranged(r, "energy_capacity", p.energy_capacity, {1.0, 1e15});
    p.hotel_power = ranged(r, "hotel_power", p.hotel_power, {0.0, 1e9});
    p.propulsion_efficiency = ranged(r, "propulsion_efficiency", p.propulsion_efficiency, {0.01, 1.0});
    p.thrust_min = ranged(r, "thrust_min", p.thrust_min, {-1e6, 0.0});
    p.thrust_max = ranged(r, "thrust_max", p.thrust_max, {0.0, 1e6, true});
    p.rudder_max = ranged(r, "rudder_max", p.rudder_max, {0.0, 1.0, true});
    p.actuator_tau = ranged(r, "actuator_tau", p.actuator_tau, {kMinDt, 1e4});
    p.max_depth_rate = ranged(r, "max_depth_rate", p.max_depth_rate, {0.0, 100.0});
    p.max_depth = ranged(r, "max_depth", p.max_depth, {0.0, 1.2e4, true});
    r.finish();
  }

  {  // randomize
    MapReader r(top.get("randomize"), "randomize", file, lines, true);
    auto& p = s.randomize;
    p.position_sigma = ranged(r, "position_sigma", p.position_sigma, kLength);
    p.yaw_sigma = ranged(r, "yaw_sigma", p.yaw_sigma, {0.0, 2.0 * 3.14159265358979323846});
    p.speed_sigma = ranged(r, "speed_sigma", p.speed_sigma, {0.0, kMaxSpeed});
    p.obstacle_sigma = ranged(r, "obstacle_sigma", p.obstacle_sigma, kLength);
    p.uniform_start_team = r.string("uniform_start_team", "");
    p.uniform_start_margin = ranged(r, "uniform_start_margin", 0.0, kLength);
    p.uniform_obstacles = r.boolean("uniform_obstacles", false);
    const double half = 0.5 * std::min(s.area.x_max - s.area.x_min, s.area.y_max - s.area.y_min);
    if (p.uniform_start_margin >= half)
      r.fail(r.at("uniform_start_margin"),
             "leaves no room: must be less than half the area's smaller side (" + fmt(half) + " m)");
    if (p.uniform_obstacles && p.obstacle_sigma > 0.0)
      r.fail(r.at("uniform_obstacles"), "excludes obstacle_sigma > 0 (obstacles are drawn or jittered, not both)");
    r.finish();
  }

  {  // teams
    if (!top.has("teams")) top.fail("teams", "missing required field");
    const YAML::Node teams = top.get("teams");
    if (!teams.IsMap() || teams.size() == 0) top.fail("teams", "expected a non-empty mapping of team name to team");
    if (teams.size() > kMaxTeams) top.fail("teams", "more than " + std::to_string(kMaxTeams) + " teams");
    for (const auto& kv : teams) {
      const std::string team = kv.first.as<std::string>();
      const std::string tp = "teams." + team;
      if (!validTeamName(team))
        throw ScenarioError(file, tp, "team names must match [a-z][a-z0-9]* (they name ROS topics)", lineOf(kv.first));
      const int team_index = static_cast<int>(s.teams.size());
      s.teams.push_back(team);
      MapReader tr(kv.second, tp, file, lines);
      if (!tr.has("vehicles")) tr.fail(tr.at("vehicles"), "missing required field");
      const YAML::Node list = tr.get("vehicles");
      if (!list.IsSequence() || list.size() == 0) tr.fail(tr.at("vehicles"), "expected a non-empty list");
      if (s.vehicles.size() + list.size() > kMaxVehicles)
        tr.fail(tr.at("vehicles"), "more than " + std::to_string(kMaxVehicles) + " vehicles in the scenario");
      tr.finish();
      for (std::size_t i = 0; i < list.size(); ++i) {
        const std::string vp = tp + ".vehicles[" + std::to_string(i) + "]";
        MapReader r(list[i], vp, file, lines);
        VehicleSpec v;
        v.index = static_cast<int>(s.vehicles.size());
        v.team = team;
        v.team_index = team_index;
        v.index_in_team = static_cast<int>(i);
        v.name = team + "_" + std::to_string(i);
        if (!r.has("start")) r.fail(r.at("start"), "missing required field");
        const YAML::Node st = r.get("start");
        if (!st.IsSequence() || st.size() != 3) r.fail(r.at("start"), "expected 3 numbers [x, y, yaw]");
        for (int k = 0; k < 3; ++k) {
          double val = 0.0;
          if (!st[k].IsScalar() || !YAML::convert<double>::decode(st[k], val) || !std::isfinite(val))
            r.fail(r.at("start"), "expected 3 numbers [x, y, yaw]");
          if (k == 2 && std::fabs(val) > 100.0) r.fail(r.at("start"), "yaw must be in [-100, 100] rad");
          (k == 0 ? v.x : k == 1 ? v.y : v.yaw) = val;
        }
        v.role = r.string("role", v.role);
        v.L = ranged(r, "L", v.L, {-1e6, 1e6});
        v.max_speed = ranged(r, "max_speed", s.vehicle.max_speed, {0.0, kMaxSpeed, true});
        v.speed = ranged(r, "speed", 0.0, {0.0, v.max_speed});
        v.capacity = static_cast<int>(rangedInteger(r, "capacity", s.engagement.capacity, 0, 1000000));
        v.survival = ranged(r, "survival", 1.0, kUnit);
        v.depth = ranged(r, "depth", 0.0, {0.0, s.vehicle.max_depth});
        v.energy = ranged(r, "energy", 1.0, kUnit);
        r.finish();
        if (!s.area.contains(v.x, v.y)) r.fail(r.at("start"), "start position is outside the area");
        for (std::size_t k = 0; k < s.obstacles.size(); ++k) {
          const auto& o = s.obstacles[k];
          if (std::hypot(v.x - o.x, v.y - o.y) < o.radius + s.vehicle.collision_radius)
            r.fail(r.at("start"), "start position is inside obstacles[" + std::to_string(k) + "]");
        }
        s.vehicles.push_back(v);
      }
    }
  }

  if (!s.randomize.uniform_start_team.empty() && s.teamIndex(s.randomize.uniform_start_team) < 0)
    throw ScenarioError(file, "randomize.uniform_start_team",
                        "no team '" + s.randomize.uniform_start_team + "' in teams",
                        locate(lines, "randomize.uniform_start_team"));

  if (top.has("mission")) {  // Python-only; C++ only checks its shape
    if (!top.get("mission").IsMap()) top.fail("mission", "expected a mapping");
  } else {
    top.get("mission");
  }
  top.finish();
  try {
    checkPeriods(s, s.dt);
  } catch (const ScenarioError& e) {
    throw e.at(locate(lines, e.path()));
  }
  return s;
}

}  // namespace

int Scenario::teamIndex(const std::string& team) const {
  for (std::size_t i = 0; i < teams.size(); ++i)
    if (teams[i] == team) return static_cast<int>(i);
  return -1;
}

int Scenario::vehicleIndex(const std::string& n) const {
  for (std::size_t i = 0; i < vehicles.size(); ++i)
    if (vehicles[i].name == n) return static_cast<int>(i);
  return -1;
}

int stepsPerPeriod(double period, double dt) {
  if (!(period > dt * (1.0 + 1e-9))) return 1;
  const double n = std::round(period / dt);
  // checkPeriods bounds n far below this; the clamp only keeps the cast defined for any input.
  return n >= static_cast<double>(kMaxStepsPerPeriod) ? kMaxStepsPerPeriod : static_cast<int>(n);
}

void checkPeriods(const Scenario& s, double dt, bool sensors, bool coverage) {
  if (!(dt >= kMinDt && dt <= kMaxDt)) {
    std::ostringstream m;
    m << "the physics step must be in [" << kMinDt << ", " << kMaxDt << "] s (got " << dt << ")";
    throw ScenarioError(s.file, "dt", m.str());
  }
  // RK4 integrates the actuator lag stably while dt / tau stays below 2.78.
  if (s.vehicle.actuator_tau < dt / 2.0) {
    std::ostringstream m;
    m << s.vehicle.actuator_tau << " s is shorter than half the physics step dt = " << dt
      << " s (the actuator lag would be unstable)";
    throw ScenarioError(s.file, "vehicle.actuator_tau", m.str());
  }
  // RK4 on the hull dynamics stays stable while dt times the top speed (thrust_max against the
  // surge drag) stays below about 1.1 m (measured over thrust_max 12 .. 1000 N); 0.8 m keeps a margin.
  const double top_speed = std::sqrt(s.vehicle.thrust_max / -RemusParams().Xuu);
  if (top_speed * dt > kMaxStepTravel) {
    std::ostringstream m;
    m << "the physics step " << dt << " s is too long for a top speed of " << top_speed << " m/s (vehicle.thrust_max "
      << s.vehicle.thrust_max << " N): dt x top speed must be <= " << kMaxStepTravel
      << " m, i.e. dt <= " << kMaxStepTravel / top_speed << " s, or the integration diverges";
    throw ScenarioError(s.file, "dt", m.str());
  }
  struct P {
    const char* path;
    double v;
    bool on;
  } periods[] = {{"control.speed_period", s.control.speed_period, true},
                 {"control.heading_period", s.control.heading_period, true},
                 {"sensors.update_period", s.sensors.update_period, sensors},
                 {"coverage.update_period", s.coverage.update_period, coverage}};
  for (const auto& p : periods) {
    if (!p.on || p.v <= dt * (1.0 + 1e-9)) continue;
    const double n = p.v / dt;
    if (n > kMaxStepsPerPeriod) {
      std::ostringstream m;
      m << p.v << " s is more than " << kMaxStepsPerPeriod << " physics steps of dt = " << dt << " s";
      throw ScenarioError(s.file, p.path, m.str());
    }
    if (std::fabs(n - std::round(n)) > 1e-6 * n) {
      std::ostringstream m;
      m << p.v << " s is not a whole multiple of the physics step dt = " << dt << " s";
      throw ScenarioError(s.file, p.path, m.str());
    }
  }
}

namespace {

// Nesting and size limits of a scenario file: far above what a scenario needs (its deepest field
// is 5 levels down), far below what would exhaust memory or the stack.
constexpr std::size_t kMaxFileBytes = 16u << 20;
constexpr int kMaxNesting = 64;

void checkNesting(const YAML::Node& n, int depth, const std::string& label) {
  if (!n.IsMap() && !n.IsSequence()) return;
  if (depth > kMaxNesting) {
    throw ScenarioError(label, "", "nesting deeper than " + std::to_string(kMaxNesting) + " levels", lineOf(n));
  }
  for (const auto& item : n) {
    if (n.IsMap()) {
      checkNesting(item.first, depth + 1, label);
      checkNesting(item.second, depth + 1, label);
    } else {
      checkNesting(item, depth + 1, label);
    }
  }
}

}  // namespace

Scenario parseScenario(const std::string& text, const std::string& label) {
  if (text.size() > kMaxFileBytes)
    throw ScenarioError(label, "", "the file is larger than " + std::to_string(kMaxFileBytes >> 20) + " MiB");
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::DeepRecursion& e) {
    throw ScenarioError(label, "", "nesting deeper than " + std::to_string(kMaxNesting) + " levels", e.mark.line + 1);
  } catch (const YAML::ParserException& e) {
    throw ScenarioError(label, "",
                        "YAML syntax error: " + e.msg + " (column " + std::to_string(e.mark.column + 1) + ")",
                        e.mark.line + 1);
  }
  try {
    checkNesting(root, 1, label);
    return parseNode(root, label);
  } catch (const ScenarioError&) {
    throw;
  } catch (const YAML::Exception& e) {
    throw ScenarioError(label, "", std::string("malformed YAML: ") + e.msg);
  }
}

Scenario loadScenario(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ScenarioError(path, "", "cannot open the file");
  std::stringstream buf;
  buf << in.rdbuf();
  return parseScenario(buf.str(), path);
}

}  // namespace auv
