#include "auv_dynamics_cpp/world.hpp"

#include <algorithm>
#include <cmath>

namespace auv {

namespace {

RemusParams modelParams(const VehicleParams& v) {
  RemusParams p;
  p.thrust_min = v.thrust_min;
  p.thrust_max = v.thrust_max;
  p.rudder_max = v.rudder_max;
  p.actuator_tau = v.actuator_tau;
  p.max_depth_rate = v.max_depth_rate;
  return p;
}

// A contact is kept (no new collision event) while the hull stays within this
// distance of the surface it touched.
constexpr double kContactHysteresis = 0.1;  // m

std::uint64_t streamSeed(std::uint64_t seed, std::uint64_t stream) {
  std::uint64_t s = seed ^ (0xD1B54A32D192ED03ULL * (stream + 1));
  return splitmix64(s);
}

}  // namespace

World::World(std::shared_ptr<const Scenario> scenario, std::uint64_t seed, const WorldOptions& opt)
    : sc_(std::move(scenario)), opt_(opt) {
  const Scenario& s = *sc_;
  dt_ = opt.dt > 0.0 ? opt.dt : s.dt;
  if (dt_ > 1.0) throw ScenarioError(s.file, "dt", "the physics step must be <= 1 s");
  checkPeriods(s, dt_, opt.sensors, opt.coverage);
  model_.setParams(modelParams(s.vehicle));
  speed_every_ = stepsPerPeriod(s.control.speed_period, dt_);
  heading_every_ = stepsPerPeriod(s.control.heading_period, dt_);
  sensor_every_ = stepsPerPeriod(s.sensors.update_period, dt_);
  coverage_every_ = stepsPerPeriod(s.coverage.update_period, dt_);
  p_detect_update_ = 1.0 - std::pow(1.0 - s.sensors.detection_prob_per_s, sensor_every_ * dt_);
  // Classified once held for at least the dwell, counted in sonar updates.
  dwell_updates_ = static_cast<int>(std::ceil(s.sensors.classification_dwell / (sensor_every_ * dt_) - 1e-9));

  const int nv = static_cast<int>(s.vehicles.size());
  veh_.resize(nv);
  const double rmax = model_.params().rudder_max;
  speed_pid_.assign(nv, IncrementalPid(s.control.speed_gains, s.vehicle.thrust_min, s.vehicle.thrust_max, false));
  heading_pid_.assign(nv, IncrementalPid(s.control.heading_gains, -rmax, rmax, true));
  obs_ = s.obstacles;
  sonar_.resize(nv, static_cast<int>(obs_.size()));
  for (std::size_t t = 0; t < s.teams.size(); ++t) cov_.emplace_back(s.area, s.coverage.cell_size);
  cov_prev_.assign(3 * nv, 0.0);
  events_.reserve(std::min<std::size_t>(opt_.max_events, 1024));
  reset(seed);
}

void World::reset(std::uint64_t seed) {
  const Scenario& s = *sc_;
  seed_ = seed;
  steps_ = 0;
  Rng init(streamSeed(seed, 0));
  rng_.reseed(streamSeed(seed, 1));
  events_.clear();
  dropped_events_ = 0;

  const double rc = s.vehicle.collision_radius;
  obs_ = s.obstacles;
  if (s.randomize.obstacle_sigma > 0.0) {
    // Jittered obstacles never cover a nominal start position (redrawn up to
    // 100 times, else left where the file puts them).
    for (auto& o : obs_) {
      const ObstacleSpec nominal = o;
      for (int attempt = 0; attempt < 100; ++attempt) {
        o.x = nominal.x + s.randomize.obstacle_sigma * init.normal();
        o.y = nominal.y + s.randomize.obstacle_sigma * init.normal();
        bool clear = true;
        for (const auto& v : s.vehicles)
          if (std::hypot(v.x - o.x, v.y - o.y) < o.radius + rc) clear = false;
        if (clear) break;
        o = nominal;
      }
    }
  }

  auto startOk = [&](double x, double y) {
    if (!s.area.contains(x, y)) return false;
    for (const auto& o : obs_)
      if (std::hypot(x - o.x, y - o.y) < o.radius + rc) return false;
    return true;
  };

  for (std::size_t i = 0; i < veh_.size(); ++i) {
    const VehicleSpec& spec = s.vehicles[i];
    VehicleState v;
    double x = spec.x, y = spec.y;
    if (s.randomize.position_sigma > 0.0) {
      bool ok = false;
      for (int attempt = 0; attempt < 100 && !ok; ++attempt) {
        const double cx = spec.x + s.randomize.position_sigma * init.normal();
        const double cy = spec.y + s.randomize.position_sigma * init.normal();
        if (startOk(cx, cy)) {
          x = cx;
          y = cy;
          ok = true;
        }
      }
    }
    double yaw = spec.yaw;
    if (s.randomize.yaw_sigma > 0.0) yaw += s.randomize.yaw_sigma * init.normal();
    double speed = spec.speed;
    if (s.randomize.speed_sigma > 0.0)
      speed = std::min(std::max(speed + s.randomize.speed_sigma * init.normal(), 0.0), spec.max_speed);
    v.dyn.x = x;
    v.dyn.y = y;
    v.dyn.yaw = wrapAngle(yaw);
    v.dyn.u = speed;
    v.dyn.thrust = model_.clampThrust(-model_.params().Xuu * speed * speed);
    v.dyn.depth = spec.depth;
    v.survival = spec.survival;
    v.capacity = spec.capacity;
    v.energy = spec.energy;
    v.speed_cmd = speed;
    v.heading_cmd = v.dyn.yaw;
    v.depth_cmd = spec.depth;
    v.cmd_time = 0.0;
    v.thrust_cmd = v.dyn.thrust;
    v.outside = !s.area.contains(x, y);
    veh_[i] = v;
    speed_pid_[i].reset(v.dyn.thrust);
    heading_pid_[i].reset(0.0);
    cov_prev_[3 * i] = x;
    cov_prev_[3 * i + 1] = y;
    cov_prev_[3 * i + 2] = v.dyn.yaw;
  }
  sonar_.clear();
  for (auto& c : cov_) c.clear();
}

void World::setCommand(int i, double speed, double heading, double depth) {
  VehicleState& v = veh_[i];
  // A NaN part (or an infinite heading) keeps the previous set-point, so NaN never enters the state.
  if (!std::isnan(speed)) v.speed_cmd = std::min(std::max(speed, 0.0), sc_->vehicles[i].max_speed);
  if (std::isfinite(heading)) v.heading_cmd = wrapAngle(heading);
  if (!std::isnan(depth)) v.depth_cmd = std::min(std::max(depth, 0.0), sc_->vehicle.max_depth);
  v.cmd_time = time();
  v.cmd_stale = false;
}

void World::pushEvent(std::uint8_t type, int vehicle, int other_vehicle, int other_obstacle, double value) {
  if (events_.size() >= opt_.max_events) {
    ++dropped_events_;
    return;
  }
  Event e;
  e.time = time();
  e.type = type;
  e.vehicle = vehicle;
  e.other_vehicle = other_vehicle;
  e.other_obstacle = other_obstacle;
  if (vehicle >= 0) {
    e.x = veh_[vehicle].dyn.x;
    e.y = veh_[vehicle].dyn.y;
  }
  e.value = value;
  events_.push_back(e);
}

void World::step(int n) {
  for (int k = 0; k < n; ++k) {
    const bool speed_due = (steps_ % speed_every_) == 0;
    const bool heading_due = (steps_ % heading_every_) == 0;
    controlStep(speed_due, heading_due);
    physicsStep();
    ++steps_;
    safetyStep();
    if (opt_.sensors && steps_ % sensor_every_ == 0) sonarStep();
    if (opt_.coverage && steps_ % coverage_every_ == 0) coverageStep();
  }
}

void World::controlStep(bool speed_due, bool heading_due) {
  const ControlParams& c = sc_->control;
  const double t = time();
  const int nv = static_cast<int>(veh_.size());
  for (int i = 0; i < nv; ++i) {
    VehicleState& v = veh_[i];
    if (!v.alive) continue;
    if (c.command_timeout > 0.0 && !v.cmd_stale && t - v.cmd_time > c.command_timeout + 1e-9) {
      v.cmd_stale = true;
      v.speed_cmd = 0.0;
    }
    if (speed_due) {
      if (v.energy <= 0.0) {
        speed_pid_[i].reset(0.0);
        v.thrust_cmd = 0.0;
      } else {
        v.thrust_cmd = speed_pid_[i].update(v.speed_cmd - v.dyn.u);
      }
    }
    if (heading_due) {
      // Predicted heading error; the PID wraps it. Positive error needs a
      // positive yaw rate, which needs a NEGATIVE rudder angle (N_uudr < 0).
      const double e = v.heading_cmd - v.dyn.yaw - c.heading_rate_lead * v.dyn.r;
      v.rudder_cmd = -heading_pid_[i].update(e);
    }
  }
}

void World::physicsStep() {
  const VehicleParams& vp = sc_->vehicle;
  const double inv_cap = 1.0 / vp.energy_capacity;
  const double inv_eta = 1.0 / vp.propulsion_efficiency;
  for (auto& v : veh_) {
    if (!v.alive) continue;
    model_.step(v.dyn, v.thrust_cmd, v.rudder_cmd, v.depth_cmd, dt_);
    if (v.energy > 0.0) {
      const double power = vp.hotel_power + std::fabs(v.dyn.thrust * v.dyn.u) * inv_eta;
      v.energy = std::max(0.0, v.energy - power * dt_ * inv_cap);
    }
  }
}

void World::safetyStep() {
  const Scenario& s = *sc_;
  const double rc = s.vehicle.collision_radius;
  const int nv = static_cast<int>(veh_.size());
  const int no = static_cast<int>(obs_.size());
  for (int i = 0; i < nv; ++i) {
    VehicleState& v = veh_[i];
    if (!v.alive) continue;
    RemusState& d = v.dyn;
    int touching = -1;
    for (int k = 0; k < no; ++k) {
      const ObstacleSpec& o = obs_[k];
      const double dx = d.x - o.x, dy = d.y - o.y;
      const double rr = o.radius + rc;
      const double d2 = dx * dx + dy * dy;
      const double band = rr + kContactHysteresis;
      if (d2 >= band * band) continue;
      // Still in contact (within the hysteresis band): no new event while a
      // vehicle slides along the obstacle.
      if (v.touching_obstacle == k || d2 < rr * rr) touching = k;
      if (d2 >= rr * rr) continue;
      const double dist = std::sqrt(d2);
      double nx = 1.0, ny = 0.0;
      if (dist > 1e-12) {
        nx = dx / dist;
        ny = dy / dist;
      }
      // Put the hull back on the obstacle's surface and remove the inward
      // component of its velocity (inelastic contact).
      d.x = o.x + rr * nx;
      d.y = o.y + rr * ny;
      const double c = std::cos(d.yaw), sn = std::sin(d.yaw);
      double vx = d.u * c - d.v * sn, vy = d.u * sn + d.v * c;
      const double vn = vx * nx + vy * ny;
      if (vn < 0.0) {
        vx -= vn * nx;
        vy -= vn * ny;
        d.u = vx * c + vy * sn;
        d.v = -vx * sn + vy * c;
      }
      if (v.touching_obstacle != k) {
        ++v.collisions;
        pushEvent(kCollision, i, -1, k, 0.0);
      }
    }
    v.touching_obstacle = touching;
  }
  if (rc > 0.0) {
    const double lim2 = 4.0 * rc * rc;
    const double band2 = (2.0 * rc + kContactHysteresis) * (2.0 * rc + kContactHysteresis);
    for (int i = 0; i < nv; ++i) {
      VehicleState& a = veh_[i];
      if (!a.alive) continue;
      int touching = -1;
      for (int j = 0; j < nv; ++j) {
        if (j == i) continue;
        VehicleState& b = veh_[j];
        if (!b.alive) continue;
        const double dx = a.dyn.x - b.dyn.x, dy = a.dyn.y - b.dyn.y;
        const double d2 = dx * dx + dy * dy;
        if (d2 >= band2) continue;
        if (a.touching_vehicle == j || d2 < lim2) touching = j;
        if (d2 < lim2 && j > i) {
          // Separate the pair symmetrically along the line of centres.
          const double dist = std::sqrt(d2);
          double nx = 1.0, ny = 0.0;
          if (dist > 1e-12) {
            nx = dx / dist;
            ny = dy / dist;
          }
          const double push = 0.5 * (2.0 * rc - dist);
          a.dyn.x += push * nx;
          a.dyn.y += push * ny;
          b.dyn.x -= push * nx;
          b.dyn.y -= push * ny;
          if (a.touching_vehicle != j && b.touching_vehicle != i) {
            ++a.collisions;
            ++b.collisions;
            pushEvent(kCollision, i, j, -1, 0.0);
          }
        }
      }
      a.touching_vehicle = touching;
    }
  }
  for (int i = 0; i < nv; ++i) {
    VehicleState& v = veh_[i];
    if (!v.alive) continue;
    const bool out = !s.area.contains(v.dyn.x, v.dyn.y);
    if (out && !v.outside) {
      ++v.out_of_bounds;
      pushEvent(kOutOfBounds, i, -1, -1, 0.0);
    }
    v.outside = out;
  }
}

void World::sonarStep() {
  const SensorParams& sp = sc_->sensors;
  const double r2 = sp.sonar_range * sp.sonar_range;
  const int nv = static_cast<int>(veh_.size());
  const int no = static_cast<int>(obs_.size());
  for (int i = 0; i < nv; ++i) {
    const VehicleState& a = veh_[i];
    if (!a.alive) continue;
    const int team = sc_->vehicles[i].team_index;
    for (int j = 0; j < nv + no; ++j) {
      std::int32_t& h = sonar_.held(i, j);
      bool in_range;
      std::uint8_t kind;
      if (j < nv) {
        if (j == i) continue;
        const VehicleState& b = veh_[j];
        if (!b.alive) {
          h = -1;
          continue;
        }
        const double dx = b.dyn.x - a.dyn.x, dy = b.dyn.y - a.dyn.y;
        in_range = dx * dx + dy * dy <= r2;
        kind = sc_->vehicles[j].team_index == team ? kFriend : kEnemy;
      } else {
        const ObstacleSpec& o = obs_[j - nv];
        const double dx = o.x - a.dyn.x, dy = o.y - a.dyn.y;
        const double edge = std::sqrt(dx * dx + dy * dy) - o.radius;
        in_range = edge <= sp.sonar_range;
        kind = kObstacle;
      }
      if (!in_range) {
        h = -1;
        continue;
      }
      const int ov = j < nv ? j : -1, oo = j < nv ? -1 : j - nv;
      if (h >= 0) {
        ++h;
        if (h == dwell_updates_) pushEvent(kClassification, i, ov, oo, kind);
      } else if (rng_.uniform() < p_detect_update_) {
        h = 0;
        pushEvent(kDetection, i, ov, oo, 0.0);
        if (dwell_updates_ == 0) pushEvent(kClassification, i, ov, oo, kind);
      }
    }
  }
}

void World::coverageStep() {
  const double w = sc_->sensors.swath_half_width;
  const double t = time();
  const double revisit = sc_->coverage.revisit_time;
  const int nv = static_cast<int>(veh_.size());
  for (int i = 0; i < nv; ++i) {
    const VehicleState& v = veh_[i];
    double* prev = &cov_prev_[3 * i];
    if (v.alive && w > 0.0) {
      const double n0x = -std::sin(prev[2]) * w, n0y = std::cos(prev[2]) * w;
      const double n1x = -std::sin(v.dyn.yaw) * w, n1y = std::cos(v.dyn.yaw) * w;
      cov_[sc_->vehicles[i].team_index].sweep(i, prev[0] + n0x, prev[1] + n0y, prev[0] - n0x, prev[1] - n0y,
                                              v.dyn.x - n1x, v.dyn.y - n1y, v.dyn.x + n1x, v.dyn.y + n1y, t,
                                              revisit);
    }
    prev[0] = v.dyn.x;
    prev[1] = v.dyn.y;
    prev[2] = v.dyn.yaw;
  }
}

void World::disable(int i) {
  VehicleState& v = veh_[i];
  v.alive = false;
  v.dyn.u = v.dyn.v = v.dyn.r = 0.0;
  v.dyn.thrust = v.dyn.rudder = 0.0;
  v.thrust_cmd = v.rudder_cmd = 0.0;
  v.touching_obstacle = v.touching_vehicle = -1;
  const int n = sonar_.targets();
  for (int j = 0; j < n; ++j) sonar_.held(i, j) = -1;
  for (int k = 0; k < vehicleCount(); ++k) sonar_.held(k, i) = -1;
}

int World::strike(int shooter, int target) {
  const int nv = vehicleCount();
  if (shooter < 0 || shooter >= nv) return kStrikeInvalidTarget;
  VehicleState& a = veh_[shooter];
  if (!a.alive) return kStrikeShooterDisabled;
  if (target < 0 || target >= nv || target == shooter) return kStrikeInvalidTarget;
  VehicleState& b = veh_[target];
  if (!b.alive || sc_->vehicles[target].team_index == sc_->vehicles[shooter].team_index)
    return kStrikeInvalidTarget;
  if (a.capacity <= 0) return kStrikeNoCapacity;
  const EngagementParams& e = sc_->engagement;
  const double t = time();
  if (t - a.last_strike_time < e.reload_time - 1e-9) return kStrikeReloading;
  const double dist = std::hypot(a.dyn.x - b.dyn.x, a.dyn.y - b.dyn.y);
  if (dist > e.strike_range) return kStrikeOutOfRange;
  --a.capacity;
  ++a.strikes_made;
  a.last_strike_time = t;
  const bool hit = rng_.uniform() < e.hit_probability;
  pushEvent(kStrike, shooter, target, -1, hit ? 1.0 : 0.0);
  if (!hit) return kStrikeMiss;
  b.survival *= (1.0 - e.damage);
  pushEvent(kHit, target, shooter, -1, b.survival);
  if (b.survival < e.destroy_below) {
    disable(target);
    pushEvent(kDestroyed, target, shooter, -1, b.survival);
    return kStrikeDestroyed;
  }
  return kStrikeHit;
}

int World::contactCount(int i) const {
  int n = 0;
  for (int j = 0; j < sonar_.targets(); ++j)
    if (sonar_.held(i, j) >= 0) ++n;
  return n;
}

int World::contacts(int i, Contact* out, int max_n) const {
  const int nv = vehicleCount();
  const VehicleState& a = veh_[i];
  const double period = sensorPeriod();
  const int team = sc_->vehicles[i].team_index;
  // Insertion into a list kept sorted by range; max_n is small.
  int n = 0;
  for (int j = 0; j < sonar_.targets(); ++j) {
    const std::int32_t h = sonar_.held(i, j);
    if (h < 0) continue;
    Contact c;
    c.held_time = h * period;
    const bool classified = h >= dwell_updates_;
    if (j < nv) {
      const VehicleState& b = veh_[j];
      c.vehicle = j;
      c.x = b.dyn.x;
      c.y = b.dyn.y;
      c.range = std::hypot(c.x - a.dyn.x, c.y - a.dyn.y);
      c.kind = classified ? (sc_->vehicles[j].team_index == team ? kFriend : kEnemy) : kUnknown;
    } else {
      const ObstacleSpec& o = obs_[j - nv];
      c.obstacle = j - nv;
      c.x = o.x;
      c.y = o.y;
      c.radius = o.radius;
      c.range = std::max(0.0, std::hypot(c.x - a.dyn.x, c.y - a.dyn.y) - o.radius);
      c.kind = classified ? kObstacle : kUnknown;
    }
    c.bearing = std::atan2(c.y - a.dyn.y, c.x - a.dyn.x);
    int pos = n;
    while (pos > 0 && out[pos - 1].range > c.range) --pos;
    if (pos >= max_n) continue;
    const int last = std::min(n, max_n - 1);
    for (int k = last; k > pos; --k) out[k] = out[k - 1];
    out[pos] = c;
    if (n < max_n) ++n;
  }
  return n;
}

bool World::commsLink(int i, int j) const {
  if (i == j) return veh_[i].alive;
  const VehicleState& a = veh_[i];
  const VehicleState& b = veh_[j];
  if (!a.alive || !b.alive) return false;
  const double r = sc_->sensors.comms_range;
  const double dx = a.dyn.x - b.dyn.x, dy = a.dyn.y - b.dyn.y;
  return dx * dx + dy * dy <= r * r;
}

}  // namespace auv
