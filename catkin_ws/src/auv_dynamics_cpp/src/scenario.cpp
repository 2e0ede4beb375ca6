#include "auv_dynamics_cpp/scenario.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>

namespace auv {
namespace {

std::string joinPath(const std::string& base, const std::string& key) {
  return base.empty() ? key : base + "." + key;
}

std::string nodeKindName(const YAML::Node& n) {
  switch (n.Type()) {
    case YAML::NodeType::Null: return "null";
    case YAML::NodeType::Scalar: return "a scalar '" + n.Scalar() + "'";
    case YAML::NodeType::Sequence: return "a list";
    case YAML::NodeType::Map: return "a mapping";
    default: return "nothing";
  }
}

// Strict reader of one YAML mapping: every key must be consumed by a typed
// accessor, and finish() reports the first key nobody asked for.
class MapReader {
 public:
  MapReader(const YAML::Node& node, std::string path, const std::string& file, bool allow_null = false)
      : node_(node), path_(std::move(path)), file_(file) {
    if (allow_null && (!node || node.IsNull())) {
      empty_ = true;
      return;
    }
    if (!node.IsMap()) fail(path_, "expected a mapping, got " + nodeKindName(node));
    std::set<std::string> seen;
    for (const auto& kv : node) {
      const std::string k = kv.first.as<std::string>();
      if (!seen.insert(k).second) fail(at(k), "duplicate field");
    }
  }

  [[noreturn]] void fail(const std::string& path, const std::string& msg) const {
    throw ScenarioError(file_, path, msg);
  }
  std::string at(const std::string& key) const { return joinPath(path_, key); }

  bool has(const std::string& key) {
    allowed_.insert(key);
    return !empty_ && node_[key] && !node_[key].IsNull();
  }

  YAML::Node get(const std::string& key) {
    allowed_.insert(key);
    if (empty_) return YAML::Node();
    return node_[key];
  }

  double number(const std::string& key, double def) {
    return has(key) ? toNumber(get(key), at(key)) : def;
  }
  double number(const std::string& key) {
    if (!has(key)) fail(at(key), "missing required field");
    return toNumber(get(key), at(key));
  }
  long long integer(const std::string& key, long long def) {
    return has(key) ? toInteger(get(key), at(key)) : def;
  }
  bool boolean(const std::string& key, bool def) {
    if (!has(key)) return def;
    const YAML::Node n = get(key);
    bool v = def;
    if (!n.IsScalar() || !YAML::convert<bool>::decode(n, v)) fail(at(key), "expected true or false, got " + nodeKindName(n));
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
        fail(at(k), "unknown field (allowed here: " + list + ")");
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

 private:
  YAML::Node node_;
  std::string path_;
  const std::string& file_;
  std::set<std::string> allowed_;
  bool empty_ = false;
};

void requirePositive(const MapReader& r, const std::string& key, double v) {
  if (!(v > 0.0)) r.fail(r.at(key), "must be > 0 (got " + std::to_string(v) + ")");
}
void requireNonNegative(const MapReader& r, const std::string& key, double v) {
  if (!(v >= 0.0)) r.fail(r.at(key), "must be >= 0 (got " + std::to_string(v) + ")");
}
void requireUnit(const MapReader& r, const std::string& key, double v) {
  if (!(v >= 0.0 && v <= 1.0)) r.fail(r.at(key), "must be in [0, 1] (got " + std::to_string(v) + ")");
}

PidGains readGains(MapReader& parent, const std::string& key, const PidGains& def) {
  if (!parent.has(key)) {
    parent.get(key);
    return def;
  }
  MapReader r(parent.get(key), parent.at(key), parent.file());
  PidGains g;
  g.kp = r.number("kp", def.kp);
  g.ki = r.number("ki", def.ki);
  g.kd = r.number("kd", def.kd);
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
  if (!root || root.IsNull()) throw ScenarioError(file, "", "the file is empty");
  MapReader top(root, "", file);

  s.name = top.string("name");
  s.description = top.string("description", "");
  {
    const long long seed = top.integer("seed", 0);
    if (seed < 0) top.fail("seed", "must be >= 0");
    s.seed = static_cast<std::uint64_t>(seed);
  }
  s.time_budget = top.number("time_budget");
  requirePositive(top, "time_budget", s.time_budget);
  s.dt = top.number("dt", 0.02);
  requirePositive(top, "dt", s.dt);
  if (s.dt > 1.0) top.fail("dt", "must be <= 1 s (got " + std::to_string(s.dt) + ")");

  {  // area
    if (!top.has("area")) top.fail("area", "missing required field");
    MapReader r(top.get("area"), "area", file);
    s.area.x_min = r.number("x_min");
    s.area.x_max = r.number("x_max");
    s.area.y_min = r.number("y_min");
    s.area.y_max = r.number("y_max");
    r.finish();
    if (!(s.area.x_max > s.area.x_min)) r.fail("area.x_max", "must be greater than area.x_min");
    if (!(s.area.y_max > s.area.y_min)) r.fail("area.y_max", "must be greater than area.y_min");
  }

  if (top.has("obstacles")) {  // obstacles
    const YAML::Node list = top.get("obstacles");
    if (!list.IsSequence()) top.fail("obstacles", "expected a list, got " + nodeKindName(list));
    for (std::size_t i = 0; i < list.size(); ++i) {
      const std::string p = "obstacles[" + std::to_string(i) + "]";
      MapReader r(list[i], p, file);
      ObstacleSpec o;
      o.x = r.number("x");
      o.y = r.number("y");
      o.radius = r.number("radius");
      r.finish();
      requirePositive(r, "radius", o.radius);
      s.obstacles.push_back(o);
    }
  } else {
    top.get("obstacles");
  }

  {  // sensors
    MapReader r(top.get("sensors"), "sensors", file, true);
    auto& p = s.sensors;
    p.sonar_range = r.number("sonar_range", p.sonar_range);
    requireNonNegative(r, "sonar_range", p.sonar_range);
    p.detection_prob_per_s = r.number("detection_prob_per_s", p.detection_prob_per_s);
    requireUnit(r, "detection_prob_per_s", p.detection_prob_per_s);
    p.classification_dwell = r.number("classification_dwell", p.classification_dwell);
    requireNonNegative(r, "classification_dwell", p.classification_dwell);
    p.swath_half_width = r.number("swath_half_width", p.swath_half_width);
    requireNonNegative(r, "swath_half_width", p.swath_half_width);
    p.comms_range = r.number("comms_range", p.comms_range);
    requireNonNegative(r, "comms_range", p.comms_range);
    p.update_period = r.number("update_period", p.update_period);
    requirePositive(r, "update_period", p.update_period);
    const long long k = r.integer("max_contacts", p.max_contacts);
    if (k < 1 || k > 1024) r.fail(r.at("max_contacts"), "must be in [1, 1024]");
    p.max_contacts = static_cast<int>(k);
    r.finish();
  }

  {  // engagement
    MapReader r(top.get("engagement"), "engagement", file, true);
    auto& p = s.engagement;
    p.strike_range = r.number("strike_range", p.strike_range);
    requireNonNegative(r, "strike_range", p.strike_range);
    p.hit_probability = r.number("hit_probability", p.hit_probability);
    requireUnit(r, "hit_probability", p.hit_probability);
    const long long c = r.integer("capacity", p.capacity);
    if (c < 0 || c > 1000000) r.fail(r.at("capacity"), "must be in [0, 1000000]");
    p.capacity = static_cast<int>(c);
    p.damage = r.number("damage", p.damage);
    requireUnit(r, "damage", p.damage);
    p.destroy_below = r.number("destroy_below", p.destroy_below);
    requireUnit(r, "destroy_below", p.destroy_below);
    p.reload_time = r.number("reload_time", p.reload_time);
    requireNonNegative(r, "reload_time", p.reload_time);
    r.finish();
  }

  {  // coverage
    MapReader r(top.get("coverage"), "coverage", file, true);
    auto& p = s.coverage;
    p.cell_size = r.number("cell_size", p.cell_size);
    requirePositive(r, "cell_size", p.cell_size);
    p.update_period = r.number("update_period", p.update_period);
    requirePositive(r, "update_period", p.update_period);
    p.revisit_time = r.number("revisit_time", p.revisit_time);
    requireNonNegative(r, "revisit_time", p.revisit_time);
    r.finish();
    const double nx = std::ceil((s.area.x_max - s.area.x_min) / p.cell_size);
    const double ny = std::ceil((s.area.y_max - s.area.y_min) / p.cell_size);
    if (nx * ny > 4.0e6) r.fail(r.at("cell_size"), "gives more than 4 million cells over the area");
  }

  {  // control
    MapReader r(top.get("control"), "control", file, true);
    auto& p = s.control;
    p.speed_gains = readGains(r, "speed_gains", p.speed_gains);
    p.heading_gains = readGains(r, "heading_gains", p.heading_gains);
    p.speed_period = r.number("speed_period", p.speed_period);
    requirePositive(r, "speed_period", p.speed_period);
    p.heading_period = r.number("heading_period", p.heading_period);
    requirePositive(r, "heading_period", p.heading_period);
    p.heading_rate_lead = r.number("heading_rate_lead", p.heading_rate_lead);
    requireNonNegative(r, "heading_rate_lead", p.heading_rate_lead);
    p.command_timeout = r.number("command_timeout", p.command_timeout);
    r.finish();
  }

  {  // vehicle
    MapReader r(top.get("vehicle"), "vehicle", file, true);
    auto& p = s.vehicle;
    p.collision_radius = r.number("collision_radius", p.collision_radius);
    requireNonNegative(r, "collision_radius", p.collision_radius);
    p.max_speed = r.number("max_speed", p.max_speed);
    requirePositive(r, "max_speed", p.max_speed);
    p.energy_capacity = r.number("energy_capacity", p.energy_capacity);
    requirePositive(r, "energy_capacity", p.energy_capacity);
    p.hotel_power = r.number("hotel_power", p.hotel_power);
    requireNonNegative(r, "hotel_power", p.hotel_power);
    p.propulsion_efficiency = r.number("propulsion_efficiency", p.propulsion_efficiency);
    requirePositive(r, "propulsion_efficiency", p.propulsion_efficiency);
    if (p.propulsion_efficiency > 1.0) r.fail(r.at("propulsion_efficiency"), "must be in (0, 1]");
    p.thrust_min = r.number("thrust_min", p.thrust_min);
    p.thrust_max = r.number("thrust_max", p.thrust_max);
    if (!(p.thrust_max > p.thrust_min)) r.fail(r.at("thrust_max"), "must be greater than thrust_min");
    if (p.thrust_min > 0.0) r.fail(r.at("thrust_min"), "must be <= 0");
    p.rudder_max = r.number("rudder_max", p.rudder_max);
    requirePositive(r, "rudder_max", p.rudder_max);
    if (p.rudder_max > 1.0) r.fail(r.at("rudder_max"), "must be <= 1 rad");
    p.actuator_tau = r.number("actuator_tau", p.actuator_tau);
    requirePositive(r, "actuator_tau", p.actuator_tau);
    p.max_depth_rate = r.number("max_depth_rate", p.max_depth_rate);
    requireNonNegative(r, "max_depth_rate", p.max_depth_rate);
    r.finish();
  }

  {  // randomize
    MapReader r(top.get("randomize"), "randomize", file, true);
    auto& p = s.randomize;
    p.position_sigma = r.number("position_sigma", p.position_sigma);
    requireNonNegative(r, "position_sigma", p.position_sigma);
    p.yaw_sigma = r.number("yaw_sigma", p.yaw_sigma);
    requireNonNegative(r, "yaw_sigma", p.yaw_sigma);
    p.speed_sigma = r.number("speed_sigma", p.speed_sigma);
    requireNonNegative(r, "speed_sigma", p.speed_sigma);
    p.obstacle_sigma = r.number("obstacle_sigma", p.obstacle_sigma);
    requireNonNegative(r, "obstacle_sigma", p.obstacle_sigma);
    r.finish();
  }

  {  // teams
    if (!top.has("teams")) top.fail("teams", "missing required field");
    const YAML::Node teams = top.get("teams");
    if (!teams.IsMap() || teams.size() == 0) top.fail("teams", "expected a non-empty mapping of team name to team");
    for (const auto& kv : teams) {
      const std::string team = kv.first.as<std::string>();
      const std::string tp = "teams." + team;
      if (!validTeamName(team)) throw ScenarioError(file, tp, "team names must match [a-z][a-z0-9]* (they name ROS topics)");
      const int team_index = static_cast<int>(s.teams.size());
      s.teams.push_back(team);
      MapReader tr(kv.second, tp, file);
      if (!tr.has("vehicles")) tr.fail(tr.at("vehicles"), "missing required field");
      const YAML::Node list = tr.get("vehicles");
      if (!list.IsSequence() || list.size() == 0) tr.fail(tr.at("vehicles"), "expected a non-empty list");
      tr.finish();
      for (std::size_t i = 0; i < list.size(); ++i) {
        const std::string vp = tp + ".vehicles[" + std::to_string(i) + "]";
        MapReader r(list[i], vp, file);
        VehicleSpec v;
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
          (k == 0 ? v.x : k == 1 ? v.y : v.yaw) = val;
        }
        v.role = r.string("role", v.role);
        v.L = r.number("L", v.L);
        v.max_speed = r.number("max_speed", s.vehicle.max_speed);
        requirePositive(r, "max_speed", v.max_speed);
        v.speed = r.number("speed", 0.0);
        if (v.speed < 0.0 || v.speed > v.max_speed) r.fail(r.at("speed"), "must be in [0, max_speed]");
        const long long cap = r.integer("capacity", s.engagement.capacity);
        if (cap < 0 || cap > 1000000) r.fail(r.at("capacity"), "must be in [0, 1000000]");
        v.capacity = static_cast<int>(cap);
        v.survival = r.number("survival", 1.0);
        requireUnit(r, "survival", v.survival);
        v.depth = r.number("depth", 0.0);
        requireNonNegative(r, "depth", v.depth);
        v.energy = r.number("energy", 1.0);
        requireUnit(r, "energy", v.energy);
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
    if (s.vehicles.size() > 4096) top.fail("teams", "more than 4096 vehicles");
  }

  if (top.has("mission")) {  // Python-only; C++ only checks its shape
    if (!top.get("mission").IsMap()) top.fail("mission", "expected a mapping");
  } else {
    top.get("mission");
  }
  top.finish();
  checkPeriods(s, s.dt);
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
  if (period <= dt * (1.0 + 1e-9)) return 1;
  return static_cast<int>(std::lround(period / dt));
}

void checkPeriods(const Scenario& s, double dt, bool sensors, bool coverage) {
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
    if (std::fabs(n - std::round(n)) > 1e-6 * n) {
      std::ostringstream m;
      m << p.v << " s is not a whole multiple of the physics step dt = " << dt << " s";
      throw ScenarioError(s.file, p.path, m.str());
    }
  }
}

Scenario parseScenario(const std::string& text, const std::string& label) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::ParserException& e) {
    std::ostringstream m;
    m << "line " << (e.mark.line + 1) << ", column " << (e.mark.column + 1) << ": YAML syntax error: " << e.msg;
    throw ScenarioError(label, "", m.str());
  }
  try {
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
