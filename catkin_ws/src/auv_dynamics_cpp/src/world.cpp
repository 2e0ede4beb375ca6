#include "auv_dynamics_cpp/world.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>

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

// The neighbour lists hold the pairs within the contact reach, and the sonar
// targets within sonar range, plus this margin; they stay valid until a
// vehicle has moved half of it.
constexpr double kNeighbourMargin = 20.0;  // m

std::uint64_t streamSeed(std::uint64_t seed, std::uint64_t stream) {
  std::uint64_t s = seed ^ (0xD1B54A32D192ED03ULL * (stream + 1));
  return splitmix64(s);
}

}  // namespace

World::World(std::shared_ptr<const Scenario> scenario, std::uint64_t seed, const WorldOptions& opt)
    : sc_(std::move(scenario)), opt_(opt) {
  own_lanes_ = std::make_unique<VehicleLanes>(sc_->vehicles.size());
  L_ = own_lanes_.get();
  off_ = 0;
  init(opt, seed, nullptr, 0);
}

World::World(std::shared_ptr<const Scenario> scenario, std::uint64_t seed, const WorldOptions& opt, VehicleLanes& lanes,
             std::size_t offset, CoverageStore* store, std::size_t first_grid)
    : sc_(std::move(scenario)), opt_(opt), L_(&lanes), off_(offset) {
  if (offset + sc_->vehicles.size() > lanes.size()) throw std::invalid_argument("World: lane range out of bounds");
  init(opt, seed, store, first_grid);
}

void World::init(const WorldOptions& opt, std::uint64_t seed, CoverageStore* store, std::size_t first_grid) {
  const Scenario& s = *sc_;
  dt_ = opt.dt > 0.0 ? opt.dt : s.dt;
  if (dt_ > 1.0) throw ScenarioError(s.file, "dt", "the physics step must be <= 1 s");
  checkPeriods(s, dt_, opt.sensors, opt.coverage);
  model_.setParams(modelParams(s.vehicle));
  energy_.hotel_power = s.vehicle.hotel_power;
  energy_.inv_efficiency = 1.0 / s.vehicle.propulsion_efficiency;
  energy_.inv_capacity = 1.0 / s.vehicle.energy_capacity;
  speed_every_ = stepsPerPeriod(s.control.speed_period, dt_);
  heading_every_ = stepsPerPeriod(s.control.heading_period, dt_);
  sensor_every_ = stepsPerPeriod(s.sensors.update_period, dt_);
  coverage_every_ = stepsPerPeriod(s.coverage.update_period, dt_);
  p_detect_update_ = 1.0 - std::pow(1.0 - s.sensors.detection_prob_per_s, sensor_every_ * dt_);
  // Classified once held for at least the dwell, counted in sonar updates.
  dwell_updates_ = static_cast<int>(std::ceil(s.sensors.classification_dwell / (sensor_every_ * dt_) - 1e-9));

  nv_ = static_cast<int>(s.vehicles.size());
  book_.resize(nv_);
  const double rmax = model_.params().rudder_max;
  control_.speed.gains = s.control.speed_gains;
  control_.speed.out_min = s.vehicle.thrust_min;
  control_.speed.out_max = s.vehicle.thrust_max;
  control_.speed.angular = false;
  control_.heading.gains = s.control.heading_gains;
  control_.heading.out_min = -rmax;
  control_.heading.out_max = rmax;
  control_.heading.angular = true;
  control_.heading_rate_lead = s.control.heading_rate_lead;
  obs_ = s.obstacles;
  sonar_.resize(nv_, static_cast<int>(obs_.size()));
  cov_.reserve(s.teams.size());
  for (std::size_t t = 0; t < s.teams.size(); ++t) {
    if (store && store->cells() != CoverageGrid::cellsFor(s.area, s.coverage.cell_size))
      throw std::invalid_argument("World: the coverage store's grids are not this scenario's");
    if (store)
      cov_.emplace_back(s.area, s.coverage.cell_size, store->slots(first_grid + t), store->counts(first_grid + t));
    else
      cov_.emplace_back(s.area, s.coverage.cell_size);
  }
  swept_from_.assign(nv_ + 1, 0);
  swath_sin_.assign(nv_, 0.0);
  swath_cos_.assign(nv_, 0.0);
  cov_prev_.assign(4 * nv_, 0.0);
  by_x_.resize(nv_);
  for (int i = 0; i < nv_; ++i) by_x_[i] = i;
  rank_.assign(nv_, 0);
  in_range_.assign(sonar_.words(), 0);
  team_of_.resize(nv_);
  for (int i = 0; i < nv_; ++i) team_of_[i] = s.vehicles[i].team_index;
  anchor_.assign(2 * nv_, 0.0);
  sonar_from_.assign(nv_ + 1, 0);
  obstacle_from_.assign(nv_ + 1, 0);
  // Displacements are measured as |dx| + |dy| (at least the distance); the
  // micrometre covers rounding.
  neighbour_slack_ = 0.5 * kNeighbourMargin - 1e-6;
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
  const std::string& uniform_team = s.randomize.uniform_start_team;
  if (s.randomize.uniform_obstacles) {
    // Each centre drawn uniformly so the circle lies inside the area, clear of every start
    // that is not itself drawn (those are drawn afterwards, clear of the obstacles); redrawn
    // up to 100 times, else left where the file puts it.
    for (auto& o : obs_) {
      const ObstacleSpec nominal = o;
      const double w = s.area.x_max - s.area.x_min, h = s.area.y_max - s.area.y_min;
      const double ix = std::min(o.radius, 0.5 * w), iy = std::min(o.radius, 0.5 * h);
      for (int attempt = 0; attempt < 100; ++attempt) {
        o.x = s.area.x_min + ix + (w - 2.0 * ix) * init.uniform();
        o.y = s.area.y_min + iy + (h - 2.0 * iy) * init.uniform();
        bool clear = true;
        for (const auto& v : s.vehicles)
          if (v.team != uniform_team && std::hypot(v.x - o.x, v.y - o.y) < o.radius + rc) clear = false;
        if (clear) break;
        o = nominal;
      }
    }
  }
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

  VehicleLanes& L = *L_;
  for (int i = 0; i < nv_; ++i) {
    const VehicleSpec& spec = s.vehicles[i];
    double x = spec.x, y = spec.y;
    double yaw = spec.yaw;
    const bool uniform = !uniform_team.empty() && spec.team == uniform_team;
    if (uniform) {
      // Position uniform in the area inset by uniform_start_margin, at least that far from every
      // obstacle's edge too (redrawn up to 100 times, else the file's start), heading uniform in
      // [-pi, pi).
      const double m = s.randomize.uniform_start_margin;
      const double x0 = s.area.x_min + m, y0 = s.area.y_min + m;
      const double w = s.area.x_max - s.area.x_min - 2.0 * m, h = s.area.y_max - s.area.y_min - 2.0 * m;
      for (int attempt = 0; attempt < 100; ++attempt) {
        const double cx = x0 + w * init.uniform(), cy = y0 + h * init.uniform();
        bool clear = startOk(cx, cy);
        for (const auto& o : obs_)
          if (std::hypot(cx - o.x, cy - o.y) < o.radius + rc + m) clear = false;
        if (clear) {
          x = cx;
          y = cy;
          break;
        }
      }
      yaw = -kPi + 2.0 * kPi * init.uniform();
    } else if (s.randomize.position_sigma > 0.0) {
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
    if (!uniform && s.randomize.yaw_sigma > 0.0) yaw += s.randomize.yaw_sigma * init.normal();
    double speed = spec.speed;
    if (s.randomize.speed_sigma > 0.0)
      speed = std::min(std::max(speed + s.randomize.speed_sigma * init.normal(), 0.0), spec.max_speed);
    const std::size_t k = off_ + i;
    L.x[k] = x;
    L.y[k] = y;
    L.yaw[k] = wrapAngle(yaw);
    L.u[k] = speed;
    L.v[k] = L.r[k] = 0.0;
    L.thrust[k] = model_.clampThrust(-model_.params().Xuu * speed * speed);
    L.rudder[k] = 0.0;
    L.depth[k] = spec.depth;
    L.energy[k] = spec.energy;
    L.live[k] = 1.0;
    L.thrust_cmd[k] = L.thrust[k];
    L.rudder_cmd[k] = 0.0;
    L.depth_cmd[k] = spec.depth;
    Book b;
    b.survival = spec.survival;
    b.capacity = spec.capacity;
    L.speed_cmd[k] = speed;
    L.heading_cmd[k] = L.yaw[k];
    b.cmd_time = 0.0;
    b.outside = !s.area.contains(x, y);
    book_[i] = b;
    // Controllers unprimed, holding the actuators where they are.
    L.speed_e1[k] = L.speed_e2[k] = L.speed_primed[k] = 0.0;
    L.speed_out[k] = clampLane(L.thrust[k], control_.speed.out_min, control_.speed.out_max);
    L.heading_e1[k] = L.heading_e2[k] = L.heading_primed[k] = 0.0;
    L.heading_out[k] = clampLane(0.0, control_.heading.out_min, control_.heading.out_max);
    double sn, c;
    sinCos(L.yaw[k], sn, c);
    const double w = s.sensors.swath_half_width;
    cov_prev_[4 * i] = x;
    cov_prev_[4 * i + 1] = y;
    cov_prev_[4 * i + 2] = -sn * w;
    cov_prev_[4 * i + 3] = c * w;
  }
  oldest_cmd_time_ = 0.0;
  sonar_.clear();
  for (auto& c : cov_) c.clear();
  neighbours_valid_ = false;
}

VehicleState World::vehicle(int i) const {
  const VehicleLanes& L = *L_;
  const std::size_t k = off_ + i;
  const Book& b = book_[i];
  VehicleState v;
  v.dyn.u = L.u[k];
  v.dyn.v = L.v[k];
  v.dyn.r = L.r[k];
  v.dyn.x = L.x[k];
  v.dyn.y = L.y[k];
  v.dyn.yaw = L.yaw[k];
  v.dyn.thrust = L.thrust[k];
  v.dyn.rudder = L.rudder[k];
  v.dyn.depth = L.depth[k];
  v.alive = L.live[k] != 0.0;
  v.survival = b.survival;
  v.capacity = b.capacity;
  v.energy = L.energy[k];
  v.speed_cmd = L.speed_cmd[k];
  v.heading_cmd = L.heading_cmd[k];
  v.depth_cmd = L.depth_cmd[k];
  v.cmd_time = b.cmd_time;
  v.cmd_stale = b.cmd_stale;
  v.thrust_cmd = L.thrust_cmd[k];
  v.rudder_cmd = L.rudder_cmd[k];
  v.collisions = b.collisions;
  v.out_of_bounds = b.out_of_bounds;
  v.outside = b.outside;
  v.touching_obstacle = b.touching_obstacle;
  v.touching_vehicle = b.touching_vehicle;
  v.last_strike_time = b.last_strike_time;
  v.strikes_made = b.strikes_made;
  return v;
}

std::vector<VehicleState> World::vehicles() const {
  std::vector<VehicleState> out;
  out.reserve(nv_);
  for (int i = 0; i < nv_; ++i) out.push_back(vehicle(i));
  return out;
}

void World::setCommand(int i, double speed, double heading, double depth) {
  Book& b = book_[i];
  // A NaN part (or an infinite heading) keeps the previous set-point, so NaN never enters the state.
  if (!std::isnan(speed)) L_->speed_cmd[off_ + i] = std::min(std::max(speed, 0.0), sc_->vehicles[i].max_speed);
  if (std::isfinite(heading)) L_->heading_cmd[off_ + i] = wrapAngle(heading);
  if (!std::isnan(depth)) L_->depth_cmd[off_ + i] = std::min(std::max(depth, 0.0), sc_->vehicle.max_depth);
  b.cmd_time = time();
  b.cmd_stale = false;
  oldest_cmd_time_ = std::min(oldest_cmd_time_, b.cmd_time);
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
    e.x = X(vehicle);
    e.y = Y(vehicle);
  }
  e.value = value;
  events_.push_back(e);
}

void World::step(int n) {
  for (int k = 0; k < n; ++k) {
    beginStep();
    stepLanes(model_, energy_, dt_, *L_, off_, off_ + nv_);
    endStep();
  }
}

void World::beginStep() {
  holdStep();
  controlLanes(control_, *L_, off_, off_ + nv_, speedDue(), headingDue());
}

void World::endStep() {
  ++steps_;
  safetyStep();
  if (opt_.sensors && steps_ % sensor_every_ == 0) sonarStep();
  if (opt_.coverage && steps_ % coverage_every_ == 0) coverageStep();
}

void World::holdStep() {
  const double timeout = sc_->control.command_timeout;
  const double t = time();
  // No set-point can be older than the hold limit while the oldest one is
  // not (oldest_cmd_time_ is a lower bound of the live ones): most steps
  // skip the per-vehicle check.
  if (!(timeout > 0.0 && t - oldest_cmd_time_ > timeout + 1e-9)) return;
  oldest_cmd_time_ = std::numeric_limits<double>::infinity();
  for (int i = 0; i < nv_; ++i) {
    if (!alive(i)) continue;
    Book& b = book_[i];
    if (b.cmd_stale) continue;
    if (t - b.cmd_time > timeout + 1e-9) {
      b.cmd_stale = true;
      L_->speed_cmd[off_ + i] = 0.0;
    } else {
      oldest_cmd_time_ = std::min(oldest_cmd_time_, b.cmd_time);
    }
  }
}

void World::sortByX() {
  // Insertion sort: between two steps the order barely changes, so this is
  // about one comparison per vehicle.
  const double* x = L_->x.data() + off_;
  for (int a = 1; a < nv_; ++a) {
    const int i = by_x_[a];
    const double xi = x[i];
    int b = a;
    while (b > 0 && x[by_x_[b - 1]] > xi) {
      by_x_[b] = by_x_[b - 1];
      --b;
    }
    by_x_[b] = i;
  }
}

void World::safetyStep() {
  const Scenario& s = *sc_;
  const double rc = s.vehicle.collision_radius;
  VehicleLanes& L = *L_;
  double* x = L.x.data() + off_;
  double* y = L.y.data() + off_;
  const double* live = L.live.data() + off_;
  // Only the obstacles on a vehicle's neighbour list can be within its
  // contact band (the others are left alone, as their test would).
  ensureNeighbours();
  for (int i : near_obstacle_) {
    if (live[i] == 0.0) continue;
    Book& v = book_[i];
    const std::size_t q = off_ + i;
    int touching = -1;
    for (std::int32_t n = obstacle_from_[i]; n < obstacle_from_[i + 1]; ++n) {
      const int k = obstacle_targets_[n];
      const ObstacleSpec& o = obs_[k];
      const double dx = x[i] - o.x, dy = y[i] - o.y;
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
      x[i] = o.x + rr * nx;
      checked_step_ = -1;
      y[i] = o.y + rr * ny;
      double sn, c;
      sinCos(L.yaw[q], sn, c);
      double vx = L.u[q] * c - L.v[q] * sn, vy = L.u[q] * sn + L.v[q] * c;
      const double vn = vx * nx + vy * ny;
      if (vn < 0.0) {
        vx -= vn * nx;
        vy -= vn * ny;
        L.u[q] = vx * c + vy * sn;
        L.v[q] = -vx * sn + vy * c;
      }
      if (v.touching_obstacle != k) {
        ++v.collisions;
        pushEvent(kCollision, i, -1, k, 0.0);
      }
    }
    v.touching_obstacle = touching;
  }
  if (rc > 0.0) vehicleContacts();
  // Exits and returns, again from a branch-free pass.
  const Area& area = s.area;
  flagged_.clear();
  for (int i = 0; i < nv_; ++i) {
    const bool in = (x[i] >= area.x_min) & (x[i] <= area.x_max) & (y[i] >= area.y_min) & (y[i] <= area.y_max);
    if ((live[i] != 0.0) & (in == book_[i].outside)) flagged_.push_back(i);
  }
  for (int i : flagged_) {
    Book& v = book_[i];
    const bool out = !area.contains(x[i], y[i]);
    if (out) {
      ++v.out_of_bounds;
      pushEvent(kOutOfBounds, i, -1, -1, 0.0);
    }
    v.outside = out;
  }
}

void World::ensureNeighbours() {
  // Positions change in the physics step and where contacts move vehicles,
  // which clear checked_step_.
  if (neighbours_valid_ && checked_step_ == steps_) return;
  checked_step_ = steps_;
  if (neighbours_valid_) {
    // Valid while every vehicle is within the slack of its anchor.
    const double* x = L_->x.data() + off_;
    const double* y = L_->y.data() + off_;
    const double* ax = anchor_.data();
    const double* ay = anchor_.data() + nv_;
    int moved = 0;
    for (int i = 0; i < nv_; ++i) moved |= !(std::fabs(x[i] - ax[i]) + std::fabs(y[i] - ay[i]) <= neighbour_slack_);
    if (!moved) return;
  }
  buildNeighbours();
}

void World::buildNeighbours() {
  // Sweep and prune over the vehicles sorted by x, with the reaches grown
  // by the margin. A pair or an obstacle left out is more than the margin
  // beyond its reach, and stays beyond it while neither end has moved more
  // than half the margin. Vehicles that are not alive are left out: they
  // come back only with reset(), which rebuilds the lists.
  sortByX();
  for (int a = 0; a < nv_; ++a) rank_[by_x_[a]] = a;
  for (int i = 0; i < nv_; ++i) {
    anchor_[i] = X(i);
    anchor_[nv_ + i] = Y(i);
  }
  const double rc = sc_->vehicle.collision_radius;
  // Obstacles within a vehicle's contact band (radius + hull + hysteresis)
  // plus the margin; a vehicle with none is touching none.
  near_obstacle_.clear();
  obstacle_targets_.clear();
  obstacle_from_[0] = 0;
  for (int i = 0; i < nv_; ++i) {
    const std::size_t first = obstacle_targets_.size();
    if (alive(i)) {
      for (std::size_t k = 0; k < obs_.size(); ++k) {
        const ObstacleSpec& o = obs_[k];
        const double dx = X(i) - o.x, dy = Y(i) - o.y;
        const double reach = o.radius + rc + kContactHysteresis + kNeighbourMargin;
        if (!(dx * dx + dy * dy >= reach * reach)) obstacle_targets_.push_back(static_cast<std::int32_t>(k));
      }
      if (obstacle_targets_.size() > first)
        near_obstacle_.push_back(i);
      else
        book_[i].touching_obstacle = -1;
    }
    obstacle_from_[i + 1] = static_cast<std::int32_t>(obstacle_targets_.size());
  }
  const double contact_reach = 4.0 * rc + kContactHysteresis + kNeighbourMargin;
  contact_pairs_.clear();
  if (rc > 0.0) {
    for (int a = 0; a < nv_; ++a) {
      const int i = by_x_[a];
      if (!alive(i)) continue;
      for (int b = a + 1; b < nv_; ++b) {
        const int j = by_x_[b];
        const double dx = X(j) - X(i);
        if (dx >= contact_reach) break;
        if (!alive(j)) continue;
        const double dy = Y(j) - Y(i);
        if (dx * dx + dy * dy >= contact_reach * contact_reach) continue;
        contact_pairs_.emplace_back(std::min(i, j), std::max(i, j));
      }
    }
    std::sort(contact_pairs_.begin(), contact_pairs_.end());
  }
  sonar_targets_.clear();
  sonar_from_[0] = 0;
  if (opt_.sensors) {
    const double range = sc_->sensors.sonar_range + kNeighbourMargin;
    const double r2 = range * range;
    for (int i = 0; i < nv_; ++i) {
      const std::size_t first = sonar_targets_.size();
      if (alive(i)) {
        const double xi = X(i), yi = Y(i);
        for (int dir = -1; dir <= 1; dir += 2) {
          for (int a = rank_[i] + dir; a >= 0 && a < nv_; a += dir) {
            const int j = by_x_[a];
            const double dx = X(j) - xi;
            if (dx * dx > r2) break;
            if (!alive(j)) continue;
            const double dy = Y(j) - yi;
            if (dx * dx + dy * dy <= r2) sonar_targets_.push_back(j);
          }
        }
        std::sort(sonar_targets_.begin() + first, sonar_targets_.end());
        for (std::size_t k = 0; k < obs_.size(); ++k) {
          const ObstacleSpec& o = obs_[k];
          const double dx = o.x - xi, dy = o.y - yi;
          const double reach = range + o.radius;
          if (dx * dx + dy * dy <= reach * reach) sonar_targets_.push_back(nv_ + static_cast<int>(k));
        }
      }
      sonar_from_[i + 1] = static_cast<std::int32_t>(sonar_targets_.size());
    }
  }
  neighbours_valid_ = true;
}

void World::vehicleContacts() {
  const double rc = sc_->vehicle.collision_radius;
  const double lim2 = 4.0 * rc * rc;
  const double band = 2.0 * rc + kContactHysteresis;
  const double band2 = band * band;
  // Broad phase: the pairs closer than the contact band plus one hull
  // diameter (what the separations below can move a pair in one step),
  // from the neighbour lists.
  ensureNeighbours();
  const double reach = band + 2.0 * rc;
  near_.clear();
  for (const auto& pr : contact_pairs_) {
    const int i = pr.first, j = pr.second;
    if (!alive(i) || !alive(j)) continue;
    const double dx = X(j) - X(i), dy = Y(j) - Y(i);
    if (dx * dx + dy * dy >= reach * reach) continue;
    near_.emplace_back(i, j);
    near_.emplace_back(j, i);
  }
  if (near_.empty()) {
    for (int i = 0; i < nv_; ++i)
      if (alive(i)) book_[i].touching_vehicle = -1;
    return;
  }
  // Contacts of the previous step decide which touches are new.
  prev_touching_.resize(nv_);
  for (int i = 0; i < nv_; ++i) {
    prev_touching_[i] = book_[i].touching_vehicle;
    if (alive(i)) book_[i].touching_vehicle = -1;
  }
  // Narrow phase in vehicle order, partners in index order: each pair is
  // separated once (by its lower index), as a full double loop would.
  std::sort(near_.begin(), near_.end());
  std::size_t p = 0;
  while (p < near_.size()) {
    const int i = near_[p].first;
    Book& a = book_[i];
    const int was_touching = prev_touching_[i];
    int touching = -1;
    for (; p < near_.size() && near_[p].first == i; ++p) {
      const int j = near_[p].second;
      Book& b = book_[j];
      const double dx = X(i) - X(j), dy = Y(i) - Y(j);
      const double d2 = dx * dx + dy * dy;
      if (d2 >= band2) continue;
      if (was_touching == j || d2 < lim2) touching = j;
      if (d2 < lim2 && j > i) {
        // Separate the pair symmetrically along the line of centres.
        const double dist = std::sqrt(d2);
        double nx = 1.0, ny = 0.0;
        if (dist > 1e-12) {
          nx = dx / dist;
          ny = dy / dist;
        }
        const double push = 0.5 * (2.0 * rc - dist);
        checked_step_ = -1;
        X(i) += push * nx;
        Y(i) += push * ny;
        X(j) -= push * nx;
        Y(j) -= push * ny;
        if (was_touching != j && prev_touching_[j] != i) {
          ++a.collisions;
          ++b.collisions;
          pushEvent(kCollision, i, j, -1, 0.0);
        }
      }
    }
    a.touching_vehicle = touching;
  }
}

void World::sonarStep() {
  const SensorParams& sp = sc_->sensors;
  const double range = sp.sonar_range;
  const double r2 = range * range;
  const double* live = L_->live.data() + off_;
  const int words = sonar_.words();
  // Each observer's targets in range come from its neighbour list, as a
  // bit set (bit j: vehicle j, bit nv_ + k: obstacle k); the held targets
  // are a bit set too, so the targets dropped and those kept or acquired
  // are found by bit operations, in index order.
  ensureNeighbours();
  for (int i = 0; i < nv_; ++i) {
    if (live[i] == 0.0) continue;
    const double xi = X(i), yi = Y(i);
    const int team = team_of_[i];
    std::uint64_t* in = in_range_.data();
    std::fill(in, in + words, 0);
    for (std::int32_t q = sonar_from_[i]; q < sonar_from_[i + 1]; ++q) {
      const int t = sonar_targets_[q];
      bool inside;
      if (t < nv_) {
        const double dx = X(t) - xi, dy = Y(t) - yi;
        inside = (live[t] != 0.0) & (dx * dx + dy * dy <= r2);
      } else {
        // Obstacles: in range when the edge is, i.e. the centre within range + radius.
        const ObstacleSpec& o = obs_[t - nv_];
        const double dx = o.x - xi, dy = o.y - yi;
        const double reach = range + o.radius;
        inside = dx * dx + dy * dy <= reach * reach;
      }
      in[t >> 6] |= static_cast<std::uint64_t>(inside) << (t & 63);
    }
    std::uint64_t* held = sonar_.heldSet(i);
    for (int w = 0; w < words; ++w) {
      // Held targets out of range (or gone) are dropped.
      for (std::uint64_t b = held[w] & ~in[w]; b != 0; b &= b - 1) sonar_.held(i, 64 * w + __builtin_ctzll(b)) = -1;
      // In-range targets in index order.
      std::uint64_t kept = 0;
      for (std::uint64_t b = in[w]; b != 0; b &= b - 1) {
        const int j = 64 * w + __builtin_ctzll(b);
        std::int32_t& h = sonar_.held(i, j);
        const int ov = j < nv_ ? j : -1, oo = j < nv_ ? -1 : j - nv_;
        const std::uint8_t kind = j >= nv_ ? kObstacle : (team_of_[j] == team ? kFriend : kEnemy);
        if (h >= 0) {
          ++h;
          if (h == dwell_updates_) pushEvent(kClassification, i, ov, oo, kind);
        } else if (rng_.uniform() < p_detect_update_) {
          h = 0;
          pushEvent(kDetection, i, ov, oo, 0.0);
          if (dwell_updates_ == 0) pushEvent(kClassification, i, ov, oo, kind);
        }
        kept |= static_cast<std::uint64_t>(h >= 0) << (j & 63);
      }
      held[w] = kept;
    }
  }
}

void World::coverageStep() {
  const double w = sc_->sensors.swath_half_width;
  const double t = time();
  const double revisit = sc_->coverage.revisit_time;
  // The headings' sines and cosines four at a time (the same bits as one by
  // one), then every vehicle's swept cells (prefetched), then the visits in
  // vehicle order, cell order: the same visits as sweeping vehicle by vehicle.
  const double* yaw = L_->yaw.data() + off_;
  double* sn = swath_sin_.data();
  double* cs = swath_cos_.data();
  int i = 0;
  for (; i + kPackLanes <= nv_; i += kPackLanes) {
    Pack s4, c4;
    sinCos(loadPack(yaw + i), s4, c4);
    storePack(sn + i, s4);
    storePack(cs + i, c4);
  }
  for (; i < nv_; ++i) sinCos(yaw[i], sn[i], cs[i]);
  swept_cells_.clear();
  const bool sweeping = w > 0.0;
  for (i = 0; i < nv_; ++i) {
    double* prev = &cov_prev_[4 * i];
    const double n1x = -sn[i] * w, n1y = cs[i] * w;
    const double x = X(i), y = Y(i);
    if (alive(i) && sweeping) {
      const double n0x = prev[2], n0y = prev[3];
      cov_[team_of_[i]].cellsIn(prev[0] + n0x, prev[1] + n0y, prev[0] - n0x, prev[1] - n0y, x - n1x, y - n1y, x + n1x,
                                y + n1y, swept_cells_);
    }
    swept_from_[i + 1] = static_cast<std::int32_t>(swept_cells_.size());
    prev[0] = x;
    prev[1] = y;
    prev[2] = n1x;
    prev[3] = n1y;
  }
  if (swept_cells_.empty()) return;
  for (i = 0; i < nv_; ++i) {
    CoverageGrid& g = cov_[team_of_[i]];
    for (std::int32_t k = swept_from_[i]; k < swept_from_[i + 1]; ++k) g.visit(swept_cells_[k], i, t, revisit);
  }
}

void World::disable(int i) {
  VehicleLanes& L = *L_;
  const std::size_t k = off_ + i;
  L.live[k] = 0.0;
  L.u[k] = L.v[k] = L.r[k] = 0.0;
  L.thrust[k] = L.rudder[k] = 0.0;
  L.thrust_cmd[k] = L.rudder_cmd[k] = 0.0;
  book_[i].touching_obstacle = book_[i].touching_vehicle = -1;
  sonar_.dropObserver(i);
  sonar_.dropTarget(i);
}

bool World::lose(int i) {
  if (i < 0 || i >= nv_ || !alive(i)) return false;
  disable(i);
  pushEvent(kDestroyed, i, -1, -1, book_[i].survival);
  return true;
}

int World::strike(int shooter, int target) {
  if (shooter < 0 || shooter >= nv_) return kStrikeInvalidTarget;
  if (!alive(shooter)) return kStrikeShooterDisabled;
  if (target < 0 || target >= nv_ || target == shooter) return kStrikeInvalidTarget;
  if (!alive(target) || sc_->vehicles[target].team_index == sc_->vehicles[shooter].team_index)
    return kStrikeInvalidTarget;
  Book& a = book_[shooter];
  Book& b = book_[target];
  if (a.capacity <= 0) return kStrikeNoCapacity;
  const EngagementParams& e = sc_->engagement;
  const double t = time();
  if (t - a.last_strike_time < e.reload_time - 1e-9) return kStrikeReloading;
  const double dist = std::hypot(X(shooter) - X(target), Y(shooter) - Y(target));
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

int World::contactCount(int i) const { return sonar_.heldCount(i); }

int World::contacts(int i, Contact* out, int max_n) const {
  const double period = sensorPeriod();
  const int team = sc_->vehicles[i].team_index;
  const double xi = X(i), yi = Y(i);
  // Insertion into a list kept sorted by range; max_n is small.
  int n = 0;
  sonar_.forEachHeld(i, [&](int j) {
    const std::int32_t h = sonar_.held(i, j);
    Contact c;
    c.held_time = h * period;
    const bool classified = h >= dwell_updates_;
    if (j < nv_) {
      c.vehicle = j;
      c.x = X(j);
      c.y = Y(j);
      c.range = std::hypot(c.x - xi, c.y - yi);
      c.kind = classified ? (team_of_[j] == team ? kFriend : kEnemy) : kUnknown;
    } else {
      const ObstacleSpec& o = obs_[j - nv_];
      c.obstacle = j - nv_;
      c.x = o.x;
      c.y = o.y;
      c.radius = o.radius;
      c.range = std::max(0.0, std::hypot(c.x - xi, c.y - yi) - o.radius);
      c.kind = classified ? kObstacle : kUnknown;
    }
    c.bearing = std::atan2(c.y - yi, c.x - xi);
    int pos = n;
    while (pos > 0 && out[pos - 1].range > c.range) --pos;
    if (pos >= max_n) return;
    const int last = std::min(n, max_n - 1);
    for (int k = last; k > pos; --k) out[k] = out[k - 1];
    out[pos] = c;
    if (n < max_n) ++n;
  });
  return n;
}

bool World::commsLink(int i, int j) const {
  if (i == j) return alive(i);
  if (!alive(i) || !alive(j)) return false;
  const double r = sc_->sensors.comms_range;
  const double dx = X(i) - X(j), dy = Y(i) - Y(j);
  return dx * dx + dy * dy <= r * r;
}

}  // namespace auv
