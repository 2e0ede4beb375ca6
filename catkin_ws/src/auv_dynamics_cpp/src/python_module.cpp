// pybind11 module `auv_world`: S independent seeded worlds of one scenario,
// numpy in and out, no per-vehicle Python loops. The API is documented in
// README.md of this package (section "Python batch API") and in the
// docstrings below; it is the interface the mission model builds rollouts on.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "auv_dynamics_cpp/batch.hpp"

namespace py = pybind11;
using namespace auv;

namespace {

struct EventRecord {
  std::int32_t world;
  double time;
  std::uint8_t type;
  std::int32_t vehicle;
  std::int32_t other_vehicle;
  std::int32_t other_obstacle;
  double x;
  double y;
  double value;
};

using DArray = py::array_t<double, py::array::c_style | py::array::forcecast>;
using IArray = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>;

// 1-D array of n items. (pybind11 2.10's array_t(count) constructor yields a
// zero stride with this toolchain, so the shape is always passed as a vector.)
template <typename T>
py::array_t<T> vec(py::ssize_t n) {
  return py::array_t<T>(std::vector<py::ssize_t>{n});
}

template <typename T>
py::array_t<T> zeros(std::vector<py::ssize_t> shape) {
  py::array_t<T> a(shape);
  std::fill(a.mutable_data(), a.mutable_data() + a.size(), T(0));
  return a;
}

class PyBatch {
 public:
  PyBatch(const std::string& path, py::object seeds, py::object dt, bool sensors, bool coverage)
      : sc_(std::make_shared<const Scenario>(loadScenario(path))) {
    build(seeds, dt, sensors, coverage);
  }

  int S() const { return batch_->worlds(); }
  int V() const { return batch_->vehicles(); }

  void build(py::object seeds, py::object dt, bool sensors, bool coverage) {
    std::vector<std::uint64_t> list;
    if (py::isinstance<py::int_>(seeds)) {
      const long long n = seeds.cast<long long>();
      if (n < 1) throw py::value_error("seeds: need at least one world");
      for (long long k = 0; k < n; ++k) list.push_back(sc_->seed + static_cast<std::uint64_t>(k));
    } else {
      for (auto item : seeds) list.push_back(item.cast<std::uint64_t>());
      if (list.empty()) throw py::value_error("seeds: need at least one world");
    }
    WorldOptions opt;
    if (!dt.is_none()) opt.dt = dt.cast<double>();
    if (!dt.is_none() && !(opt.dt > 0.0)) throw py::value_error("dt must be > 0");
    opt.sensors = sensors;
    opt.coverage = coverage;
    seeds_ = list;
    batch_ = std::make_unique<Batch>(sc_, list, opt);
  }

  // S*V values from a scalar, a (V,) array or an (S, V) array: an (S, V)
  // float64 array in C order is read where it is, anything else is
  // expanded into `store`.
  const double* expand(py::object obj, const char* what, double fill, std::vector<double>& store) const {
    const std::size_t n = static_cast<std::size_t>(S()) * V();
    if (py::isinstance<py::array_t<double>>(obj)) {
      auto a = obj.cast<py::array>();
      if (a.ndim() == 2 && a.shape(0) == S() && a.shape(1) == V() && (a.flags() & py::array::c_style))
        return static_cast<const double*>(a.data());
    }
    store.assign(n, fill);
    if (obj.is_none()) return store.data();
    DArray a = DArray::ensure(obj);
    if (!a) throw py::type_error(std::string(what) + ": expected a number or an array of numbers");
    const double* p = a.data();
    if (a.ndim() == 0 || (a.ndim() == 1 && a.shape(0) == 1)) {
      std::fill(store.begin(), store.end(), p[0]);
    } else if (a.ndim() == 1 && a.shape(0) == V()) {
      for (int s = 0; s < S(); ++s) std::copy(p, p + V(), store.begin() + static_cast<std::size_t>(s) * V());
    } else if (a.ndim() == 2 && a.shape(0) == S() && a.shape(1) == V()) {
      std::copy(p, p + n, store.begin());
    } else {
      throw py::value_error(std::string(what) + ": expected a scalar, shape (V,) or (S, V) = (" + std::to_string(S()) +
                            ", " + std::to_string(V()) + ")");
    }
    return store.data();
  }

  void setCommands(py::object speed, py::object heading, py::object depth) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    std::vector<double> sp_store, hd_store, dp_store;
    const double* sp = expand(speed, "speed", nan, sp_store);
    const double* hd = expand(heading, "heading", nan, hd_store);
    const double* dp = expand(depth, "depth", nan, dp_store);
    batch_->setCommands(sp, hd, dp);
  }

  void step(int k, int threads) {
    if (k < 0) throw py::value_error("k must be >= 0");
    py::gil_scoped_release release;
    batch_->step(k, threads);
  }

  py::dict states() const {
    const int s_n = S(), v_n = V();
    const std::size_t n = static_cast<std::size_t>(s_n) * v_n;
    std::vector<py::ssize_t> shape{s_n, v_n};
    const VehicleLanes& L = batch_->lanes();
    // The lanes are world-major (S, V) arrays already: copied whole.
    auto lane = [&](const std::vector<double>& src) {
      py::array_t<double> a(shape);
      std::memcpy(a.mutable_data(), src.data(), n * sizeof(double));
      return a;
    };
    py::array_t<double> survival(shape);
    py::array_t<bool> alive(shape), stale(shape), outside(shape);
    py::array_t<std::int32_t> capacity(shape), collisions(shape), oob(shape);
    double* sv = survival.mutable_data();
    bool *al = alive.mutable_data(), *st = stale.mutable_data(), *ou = outside.mutable_data();
    std::int32_t *ca = capacity.mutable_data(), *co = collisions.mutable_data(), *ob = oob.mutable_data();
    for (int s = 0; s < s_n; ++s) {
      const World& w = batch_->world(s);
      for (int i = 0; i < v_n; ++i) {
        const std::size_t k = static_cast<std::size_t>(s) * v_n + i;
        sv[k] = w.survival(i);
        al[k] = L.live[k] != 0.0;
        st[k] = w.commandStale(i);
        ou[k] = w.outside(i);
        ca[k] = w.capacity(i);
        co[k] = w.collisions(i);
        ob[k] = w.outOfBounds(i);
      }
    }
    py::dict d;
    d["x"] = lane(L.x);
    d["y"] = lane(L.y);
    d["yaw"] = lane(L.yaw);
    d["u"] = lane(L.u);
    d["v"] = lane(L.v);
    d["r"] = lane(L.r);
    d["depth"] = lane(L.depth);
    d["alive"] = alive;
    d["survival"] = survival;
    d["capacity"] = capacity;
    d["energy"] = lane(L.energy);
    d["thrust"] = lane(L.thrust);
    d["rudder"] = lane(L.rudder);
    d["speed_cmd"] = lane(L.speed_cmd);
    d["heading_cmd"] = lane(L.heading_cmd);
    d["depth_cmd"] = lane(L.depth_cmd);
    d["cmd_stale"] = stale;
    d["collisions"] = collisions;
    d["out_of_bounds"] = oob;
    d["outside"] = outside;
    return d;
  }

  py::dict contacts(py::object max_contacts, bool trim) const {
    const int K_max = max_contacts.is_none() ? sc_->sensors.max_contacts : max_contacts.cast<int>();
    if (K_max < 1) throw py::value_error("max_contacts must be >= 1");
    const int s_n = S(), v_n = V();
    // Trimmed: as many slots as the fullest vehicle fills (at least one);
    // every vehicle reports min(held, max_contacts) contacts.
    int K = K_max;
    if (trim) {
      K = 1;
      for (int s = 0; s < s_n; ++s)
        for (int i = 0; i < v_n; ++i) K = std::max(K, std::min(batch_->world(s).contactCount(i), K_max));
    }
    std::vector<py::ssize_t> sv{s_n, v_n}, svk{s_n, v_n, K};
    auto count = zeros<std::int32_t>(sv), total = zeros<std::int32_t>(sv);
    py::array_t<std::int32_t> vehicle(svk), obstacle(svk);
    std::fill(vehicle.mutable_data(), vehicle.mutable_data() + vehicle.size(), -1);
    std::fill(obstacle.mutable_data(), obstacle.mutable_data() + obstacle.size(), -1);
    auto kind = zeros<std::uint8_t>(svk);
    auto range = zeros<double>(svk), bearing = zeros<double>(svk), cx = zeros<double>(svk), cy = zeros<double>(svk);
    auto radius = zeros<double>(svk), held = zeros<double>(svk);
    std::vector<Contact> buf(K_max);
    // Target sets of the reported contacts (bit v: vehicle v, bit V + o: obstacle o), when they fit in
    // 64 bits: what a rollout tallies detections and classifications from, without a pass over the slots.
    const bool sets = v_n + static_cast<int>(sc_->obstacles.size()) <= 64;
    auto held_set = zeros<std::uint64_t>(sets ? sv : std::vector<py::ssize_t>{0});
    auto classified_set = zeros<std::uint64_t>(sets ? sv : std::vector<py::ssize_t>{0});
    auto enemy_set = zeros<std::uint64_t>(sets ? sv : std::vector<py::ssize_t>{0});
    for (int s = 0; s < s_n; ++s) {
      const World& w = batch_->world(s);
      for (int i = 0; i < v_n; ++i) {
        const py::ssize_t k = static_cast<py::ssize_t>(s) * v_n + i;
        const int n = w.contacts(i, buf.data(), K_max);  // n <= K
        count.mutable_data()[k] = n;
        total.mutable_data()[k] = w.contactCount(i);
        if (sets) {
          std::uint64_t h = 0, c_set = 0, e_set = 0;
          for (int c = 0; c < n; ++c) {
            const int target = buf[c].vehicle >= 0 ? buf[c].vehicle : v_n + buf[c].obstacle;
            const std::uint64_t bit = std::uint64_t{1} << target;
            h |= bit;
            if (buf[c].kind != kUnknown) c_set |= bit;
            if (buf[c].kind == kEnemy) e_set |= bit;
          }
          held_set.mutable_data()[k] = h;
          classified_set.mutable_data()[k] = c_set;
          enemy_set.mutable_data()[k] = e_set;
        }
        for (int c = 0; c < n; ++c) {
          const py::ssize_t q = k * K + c;
          vehicle.mutable_data()[q] = buf[c].vehicle;
          obstacle.mutable_data()[q] = buf[c].obstacle;
          kind.mutable_data()[q] = buf[c].kind;
          range.mutable_data()[q] = buf[c].range;
          bearing.mutable_data()[q] = buf[c].bearing;
          cx.mutable_data()[q] = buf[c].x;
          cy.mutable_data()[q] = buf[c].y;
          radius.mutable_data()[q] = buf[c].radius;
          held.mutable_data()[q] = buf[c].held_time;
        }
      }
    }
    py::dict d;
    d["count"] = count;
    d["total"] = total;
    d["vehicle"] = vehicle;
    d["obstacle"] = obstacle;
    d["kind"] = kind;
    d["range"] = range;
    d["bearing"] = bearing;
    d["x"] = cx;
    d["y"] = cy;
    d["radius"] = radius;
    d["held_time"] = held;
    if (sets) {
      d["held_set"] = held_set;
      d["classified_set"] = classified_set;
      d["enemy_set"] = enemy_set;
    }
    return d;
  }

  py::array events(bool clear) {
    std::size_t n = 0;
    for (int s = 0; s < S(); ++s) n += batch_->world(s).events().size();
    // Explicit strides: the structured dtype's item is sizeof(EventRecord).
    py::array_t<EventRecord> out(std::vector<py::ssize_t>{static_cast<py::ssize_t>(n)},
                                 std::vector<py::ssize_t>{static_cast<py::ssize_t>(sizeof(EventRecord))});
    EventRecord* p = out.mutable_data();
    std::size_t k = 0;
    for (int s = 0; s < S(); ++s) {
      World& w = batch_->world(s);
      for (const Event& e : w.events()) {
        p[k++] = EventRecord{s, e.time, e.type, e.vehicle, e.other_vehicle, e.other_obstacle, e.x, e.y, e.value};
      }
      if (clear) w.clearEvents();
    }
    return out;
  }

  py::array_t<std::int64_t> droppedEvents() const {
    auto a = vec<std::int64_t>(S());
    for (int s = 0; s < S(); ++s) a.mutable_data()[s] = static_cast<std::int64_t>(batch_->world(s).droppedEvents());
    return a;
  }

  py::array_t<std::uint16_t> coverage() const {
    const World& w0 = batch_->world(0);
    const int T = w0.teamCount();
    const int ny = w0.coverage(0).ny(), nx = w0.coverage(0).nx();
    py::array_t<std::uint16_t> a({static_cast<py::ssize_t>(S()), static_cast<py::ssize_t>(T),
                                  static_cast<py::ssize_t>(ny), static_cast<py::ssize_t>(nx)});
    std::uint16_t* p = a.mutable_data();
    const std::size_t cells = static_cast<std::size_t>(nx) * ny;
    for (int s = 0; s < S(); ++s)
      for (int t = 0; t < T; ++t) {
        batch_->world(s).coverage(t).copyCounts(p + (static_cast<std::size_t>(s) * T + t) * cells);
      }
    return a;
  }

  // The batch's coverage counts where they are: (S, T, ny, nx), read-only,
  // keeping the batch alive; they change as the worlds step.
  static py::array coverageView(py::object self) {
    const PyBatch& b = self.cast<const PyBatch&>();
    const World& w0 = b.batch_->world(0);
    const py::ssize_t T = w0.teamCount(), ny = w0.coverage(0).ny(), nx = w0.coverage(0).nx();
    const py::ssize_t item = sizeof(std::uint16_t);
    py::array_t<std::uint16_t> a({static_cast<py::ssize_t>(b.S()), T, ny, nx},
                                 {T * ny * nx * item, ny * nx * item, nx * item, item},
                                 const_cast<std::uint16_t*>(b.batch_->coverageCounts()), self);
    a.attr("setflags")(py::arg("write") = false);
    return std::move(a);
  }

  py::tuple coverageFractions() const {
    const int T = batch_->world(0).teamCount();
    py::array_t<double> cov({S(), T}), ovl({S(), T});
    for (int s = 0; s < S(); ++s)
      for (int t = 0; t < T; ++t) {
        const CoverageGrid& g = batch_->world(s).coverage(t);
        cov.mutable_data()[s * T + t] = g.coveredFraction();
        ovl.mutable_data()[s * T + t] = g.overlapFraction();
      }
    return py::make_tuple(cov, ovl);
  }

  py::array_t<bool> comms() const {
    const int v_n = V();
    py::array_t<bool> a({S(), v_n, v_n});
    bool* p = a.mutable_data();
    for (int s = 0; s < S(); ++s)
      for (int i = 0; i < v_n; ++i)
        for (int j = 0; j < v_n; ++j)
          p[(static_cast<std::size_t>(s) * v_n + i) * v_n + j] = batch_->world(s).commsLink(i, j);
    return a;
  }

  py::array_t<std::int32_t> strike(py::object targets) {
    IArray t = IArray::ensure(targets);
    if (!t || t.ndim() != 2 || t.shape(0) != S() || t.shape(1) != V())
      throw py::value_error("targets: expected an integer array of shape (S, V) = (" + std::to_string(S()) + ", " +
                            std::to_string(V()) + "), -1 for no strike");
    py::array_t<std::int32_t> res({S(), V()});
    const std::int64_t* tp = t.data();
    std::int32_t* rp = res.mutable_data();
    const int INVALID = kStrikeInvalidTarget;
    for (int s = 0; s < S(); ++s) {
      World& w = batch_->world(s);
      for (int i = 0; i < V(); ++i) {
        const std::size_t k = static_cast<std::size_t>(s) * V() + i;
        const std::int64_t target = tp[k];
        if (target < 0) {
          rp[k] = kNoStrike;
          continue;
        }
        rp[k] = target >= V() ? INVALID : w.strike(i, static_cast<int>(target));
      }
    }
    return res;
  }

  py::array_t<bool> lose(py::object which) {
    auto m = py::array_t<bool, py::array::c_style | py::array::forcecast>::ensure(which);
    if (!m || m.ndim() != 2 || m.shape(0) != S() || m.shape(1) != V())
      throw py::value_error("which: expected a bool array of shape (S, V) = (" + std::to_string(S()) + ", " +
                            std::to_string(V()) + ")");
    py::array_t<bool> res({S(), V()});
    const bool* mp = m.data();
    bool* rp = res.mutable_data();
    for (int s = 0; s < S(); ++s)
      for (int i = 0; i < V(); ++i) {
        const std::size_t k = static_cast<std::size_t>(s) * V() + i;
        rp[k] = mp[k] && batch_->world(s).lose(i);
      }
    return res;
  }

  void reset(py::object seeds) {
    if (!seeds.is_none()) {
      std::vector<std::uint64_t> list;
      for (auto item : seeds) list.push_back(item.cast<std::uint64_t>());
      if (static_cast<int>(list.size()) != S())
        throw py::value_error("reset: need exactly one seed per world (" + std::to_string(S()) + ")");
      seeds_ = list;
    }
    batch_->reset(seeds_);
  }

  py::array_t<double> obstacles() const {
    const int O = static_cast<int>(batch_->world(0).obstacles().size());
    py::array_t<double> a({S(), O, 3});
    double* p = a.mutable_data();
    for (int s = 0; s < S(); ++s) {
      const auto& obs = batch_->world(s).obstacles();
      for (int o = 0; o < O; ++o) {
        p[(static_cast<std::size_t>(s) * O + o) * 3 + 0] = obs[o].x;
        p[(static_cast<std::size_t>(s) * O + o) * 3 + 1] = obs[o].y;
        p[(static_cast<std::size_t>(s) * O + o) * 3 + 2] = obs[o].radius;
      }
    }
    return a;
  }

  static constexpr int kNoStrike = 9;

  std::shared_ptr<const Scenario> sc_;
  std::unique_ptr<Batch> batch_;
  std::vector<std::uint64_t> seeds_;
};

}  // namespace

// The C++ Scenario and its parts as read-only Python classes: the one
// description of a world's fields on both sides.
static void bindScenario(py::module_& m) {
  py::class_<PidGains>(m, "PidGains")
      .def_readonly("kp", &PidGains::kp)
      .def_readonly("ki", &PidGains::ki)
      .def_readonly("kd", &PidGains::kd);
  py::class_<Area>(m, "Area")
      .def_readonly("x_min", &Area::x_min)
      .def_readonly("x_max", &Area::x_max)
      .def_readonly("y_min", &Area::y_min)
      .def_readonly("y_max", &Area::y_max)
      .def_property_readonly("width", &Area::width)
      .def_property_readonly("height", &Area::height);
  py::class_<ObstacleSpec>(m, "ObstacleSpec")
      .def_readonly("x", &ObstacleSpec::x)
      .def_readonly("y", &ObstacleSpec::y)
      .def_readonly("radius", &ObstacleSpec::radius);
  py::class_<SensorParams>(m, "SensorParams")
      .def_readonly("sonar_range", &SensorParams::sonar_range)
      .def_readonly("detection_prob_per_s", &SensorParams::detection_prob_per_s)
      .def_readonly("classification_dwell", &SensorParams::classification_dwell)
      .def_readonly("swath_half_width", &SensorParams::swath_half_width)
      .def_readonly("comms_range", &SensorParams::comms_range)
      .def_readonly("update_period", &SensorParams::update_period)
      .def_readonly("max_contacts", &SensorParams::max_contacts);
  py::class_<EngagementParams>(m, "EngagementParams")
      .def_readonly("strike_range", &EngagementParams::strike_range)
      .def_readonly("hit_probability", &EngagementParams::hit_probability)
      .def_readonly("capacity", &EngagementParams::capacity)
      .def_readonly("damage", &EngagementParams::damage)
      .def_readonly("destroy_below", &EngagementParams::destroy_below)
      .def_readonly("reload_time", &EngagementParams::reload_time);
  py::class_<CoverageParams>(m, "CoverageParams")
      .def_readonly("cell_size", &CoverageParams::cell_size)
      .def_readonly("update_period", &CoverageParams::update_period)
      .def_readonly("revisit_time", &CoverageParams::revisit_time);
  py::class_<ControlParams>(m, "ControlParams")
      .def_readonly("speed_gains", &ControlParams::speed_gains)
      .def_readonly("heading_gains", &ControlParams::heading_gains)
      .def_readonly("speed_period", &ControlParams::speed_period)
      .def_readonly("heading_period", &ControlParams::heading_period)
      .def_readonly("heading_rate_lead", &ControlParams::heading_rate_lead)
      .def_readonly("command_timeout", &ControlParams::command_timeout);
  py::class_<VehicleParams>(m, "VehicleParams")
      .def_readonly("collision_radius", &VehicleParams::collision_radius)
      .def_readonly("max_speed", &VehicleParams::max_speed)
      .def_readonly("energy_capacity", &VehicleParams::energy_capacity)
      .def_readonly("hotel_power", &VehicleParams::hotel_power)
      .def_readonly("propulsion_efficiency", &VehicleParams::propulsion_efficiency)
      .def_readonly("thrust_min", &VehicleParams::thrust_min)
      .def_readonly("thrust_max", &VehicleParams::thrust_max)
      .def_readonly("rudder_max", &VehicleParams::rudder_max)
      .def_readonly("actuator_tau", &VehicleParams::actuator_tau)
      .def_readonly("max_depth_rate", &VehicleParams::max_depth_rate)
      .def_readonly("max_depth", &VehicleParams::max_depth);
  py::class_<RandomizeParams>(m, "RandomizeParams")
      .def_readonly("position_sigma", &RandomizeParams::position_sigma)
      .def_readonly("yaw_sigma", &RandomizeParams::yaw_sigma)
      .def_readonly("speed_sigma", &RandomizeParams::speed_sigma)
      .def_readonly("obstacle_sigma", &RandomizeParams::obstacle_sigma)
      .def_readonly("uniform_start_team", &RandomizeParams::uniform_start_team)
      .def_readonly("uniform_start_margin", &RandomizeParams::uniform_start_margin)
      .def_readonly("uniform_obstacles", &RandomizeParams::uniform_obstacles);
  py::class_<VehicleSpec>(m, "VehicleSpec")
      .def_readonly("index", &VehicleSpec::index)
      .def_readonly("name", &VehicleSpec::name)
      .def_readonly("team", &VehicleSpec::team)
      .def_readonly("team_index", &VehicleSpec::team_index)
      .def_readonly("index_in_team", &VehicleSpec::index_in_team)
      .def_property_readonly(
          "start", [](const VehicleSpec& v) { return py::make_tuple(v.x, v.y, v.yaw); },
          "(x, y, yaw) start pose as written in the file")
      .def_readonly("role", &VehicleSpec::role)
      .def_readonly("L", &VehicleSpec::L)
      .def_readonly("speed", &VehicleSpec::speed)
      .def_readonly("max_speed", &VehicleSpec::max_speed)
      .def_readonly("capacity", &VehicleSpec::capacity)
      .def_readonly("survival", &VehicleSpec::survival)
      .def_readonly("depth", &VehicleSpec::depth)
      .def_readonly("energy", &VehicleSpec::energy)
      .def("__repr__", [](const VehicleSpec& v) { return "<VehicleSpec " + v.name + ">"; });
  py::class_<Scenario>(m, "Scenario", "A parsed, validated scenario (read-only; see scenarios/FORMAT.md).")
      .def_readonly("file", &Scenario::file)
      .def_readonly("name", &Scenario::name)
      .def_readonly("description", &Scenario::description)
      .def_readonly("seed", &Scenario::seed)
      .def_readonly("time_budget", &Scenario::time_budget)
      .def_readonly("dt", &Scenario::dt)
      .def_readonly("area", &Scenario::area)
      .def_property_readonly(
          "obstacles", [](const Scenario& s) { return s.obstacles; },
          "list of ObstacleSpec (nominal centres, before per-run jitter)")
      .def_readonly("sensors", &Scenario::sensors)
      .def_readonly("engagement", &Scenario::engagement)
      .def_readonly("coverage", &Scenario::coverage)
      .def_readonly("control", &Scenario::control)
      .def_readonly("vehicle", &Scenario::vehicle)
      .def_readonly("randomize", &Scenario::randomize)
      .def_property_readonly(
          "teams", [](const Scenario& s) { return s.teams; }, "team names in file order")
      .def_property_readonly(
          "vehicles", [](const Scenario& s) { return s.vehicles; }, "list of VehicleSpec, team by team in file order")
      .def("team_index", &Scenario::teamIndex, py::arg("team"), "index into teams, -1 if unknown")
      .def("vehicle_index", &Scenario::vehicleIndex, py::arg("name"), "index into vehicles, -1 if unknown")
      .def("__repr__", [](const Scenario& s) { return "<Scenario " + s.name + " from " + s.file + ">"; });
}

PYBIND11_MODULE(auv_world, m) {
  m.doc() = R"doc(Batch fleet simulator of auv-bt (C++ core of auv_dynamics_cpp).

Batch(scenario_path, seeds, dt=None, sensors=True, coverage=True) creates S
independent worlds of the scenario's V vehicles; world s uses seed seeds[s]
(an int n means the seeds scenario.seed + 0 .. n-1). All arrays are
world-major, shape (S, V) or (S, V, K). Vehicle order is the scenario's:
team by team in file order, names '<team>_<k>'. SI units, ENU, yaw in rad
counter-clockwise from +x. See README.md of auv_dynamics_cpp for the full
reference.)doc";

  // ScenarioError: a ValueError whose str() is "file:line: field.path: message", with the parts as
  // attributes file, line (None when unknown), field ("" for the whole file) and reason.
  static py::exception<ScenarioError> scenario_error(m, "ScenarioError", PyExc_ValueError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const ScenarioError& e) {
      py::object error = py::reinterpret_borrow<py::object>(scenario_error.ptr())(e.what());
      error.attr("file") = e.file();
      error.attr("line") = e.line() > 0 ? py::object(py::int_(e.line())) : py::object(py::none());
      error.attr("field") = e.path();
      error.attr("reason") = e.reason();
      PyErr_SetObject(scenario_error.ptr(), error.ptr());
    }
  });

  PYBIND11_NUMPY_DTYPE(EventRecord, world, time, type, vehicle, other_vehicle, other_obstacle, x, y, value);

  // The world's codes, one enum each; the ROS messages carry the same values
  // (Contact.msg, Strike.srv, WorldEvent.msg), which a test checks.
  py::enum_<EventType>(m, "EventType", "WorldEvent.msg type / events()['type'].")
      .value("COLLISION", kCollision)
      .value("OUT_OF_BOUNDS", kOutOfBounds)
      .value("DETECTION", kDetection)
      .value("CLASSIFICATION", kClassification)
      .value("STRIKE", kStrike)
      .value("HIT", kHit)
      .value("DESTROYED", kDestroyed);
  py::enum_<ContactKind>(m, "ContactKind", "Contact.msg kind / contacts()['kind'].")
      .value("UNKNOWN", kUnknown)
      .value("OBSTACLE", kObstacle)
      .value("FRIEND", kFriend)
      .value("ENEMY", kEnemy);
  py::enum_<StrikeResult>(m, "StrikeResult", "Strike.srv result / strike() codes.")
      .value("MISS", kStrikeMiss)
      .value("HIT", kStrikeHit)
      .value("DESTROYED", kStrikeDestroyed)
      .value("SHOOTER_DISABLED", kStrikeShooterDisabled)
      .value("NO_CAPACITY", kStrikeNoCapacity)
      .value("RELOADING", kStrikeReloading)
      .value("OUT_OF_RANGE", kStrikeOutOfRange)
      .value("INVALID_TARGET", kStrikeInvalidTarget);
  m.attr("STRIKE_NONE") = PyBatch::kNoStrike;
  m.attr("EVENT_DTYPE") = py::dtype::of<EventRecord>();

  bindScenario(m);
  m.def("load_scenario", &loadScenario, py::arg("path"),
        "Parses and validates a scenario file; returns the Scenario with every default filled in (the "
        "free-form 'mission' mapping is not included: read it with PyYAML). Raises ScenarioError.");

  py::class_<PyBatch>(m, "Batch", "S independent seeded worlds of one scenario.")
      .def(py::init<const std::string&, py::object, py::object, bool, bool>(), py::arg("scenario"),
           py::arg("seeds") = 1, py::arg("dt") = py::none(), py::arg("sensors") = true, py::arg("coverage") = true,
           "scenario: path of a scenario YAML file. seeds: list of ints (one world each) or a count n (seeds "
           "scenario.seed .. +n-1). dt: physics step overriding the scenario's (controller and sensor periods "
           "shorter than dt run every step; longer ones must be whole multiples). sensors/coverage: switch the "
           "sonar and the coverage grid off for physics-only rollouts.")
      .def_property_readonly("num_worlds", &PyBatch::S)
      .def_property_readonly("num_vehicles", &PyBatch::V)
      .def_property_readonly("seeds", [](const PyBatch& b) { return b.seeds_; })
      .def_property_readonly(
          "time", [](const PyBatch& b) { return b.batch_->world(0).time(); }, "Sim time (s), the same in every world.")
      .def_property_readonly("step_count", [](const PyBatch& b) { return b.batch_->world(0).stepCount(); })
      .def_property_readonly("dt", [](const PyBatch& b) { return b.batch_->world(0).dt(); })
      .def_property_readonly(
          "periods",
          [](const PyBatch& b) {
            const World& w = b.batch_->world(0);
            py::dict d;
            d["speed"] = w.speedPeriod();
            d["heading"] = w.headingPeriod();
            d["sensors"] = w.sensorPeriod();
            d["coverage"] = w.coveragePeriod();
            return d;
          },
          "Effective controller, sonar and coverage periods (s) for this dt.")
      .def_property_readonly(
          "scenario", [](const PyBatch& b) { return *b.sc_; }, "The parsed Scenario (see load_scenario).")
      .def_property_readonly("names",
                             [](const PyBatch& b) {
                               std::vector<std::string> n;
                               for (const auto& v : b.sc_->vehicles) n.push_back(v.name);
                               return n;
                             })
      .def_property_readonly("teams", [](const PyBatch& b) { return b.sc_->teams; })
      .def_property_readonly(
          "team_index",
          [](const PyBatch& b) {
            auto a = vec<std::int32_t>(b.V());
            for (int i = 0; i < b.V(); ++i) a.mutable_data()[i] = b.sc_->vehicles[i].team_index;
            return a;
          },
          "(V,) int32: index into teams of each vehicle.")
      .def_property_readonly("roles",
                             [](const PyBatch& b) {
                               std::vector<std::string> n;
                               for (const auto& v : b.sc_->vehicles) n.push_back(v.role);
                               return n;
                             })
      .def_property_readonly(
          "L",
          [](const PyBatch& b) {
            auto a = vec<double>(b.V());
            for (int i = 0; i < b.V(); ++i) a.mutable_data()[i] = b.sc_->vehicles[i].L;
            return a;
          },
          "(V,) float64: cooperation/antagonism value of each vehicle (paper Eq. 2).")
      .def_property_readonly("obstacles", &PyBatch::obstacles,
                             "(S, O, 3) float64: x, y, radius of each obstacle in each world (jittered by "
                             "randomize.obstacle_sigma).")
      .def_property_readonly("coverage_shape",
                             [](const PyBatch& b) {
                               const CoverageGrid& g = b.batch_->world(0).coverage(0);
                               py::dict d;
                               d["nx"] = g.nx();
                               d["ny"] = g.ny();
                               d["cell_size"] = g.cellSize();
                               d["x_min"] = g.xMin();
                               d["y_min"] = g.yMin();
                               return d;
                             })
      .def("set_commands", &PyBatch::setCommands, py::arg("speed"), py::arg("heading") = py::none(),
           py::arg("depth") = py::none(),
           "Set-points for every vehicle: each a scalar, a (V,) or an (S, V) array. speed m/s (clamped to "
           "[0, max_speed]), heading rad, depth m. A NaN (or None) speed leaves that vehicle's command as it "
           "is and does not refresh its hold timer; a NaN heading/depth keeps the current set-point. Setting "
           "a command stamps it with the current sim time (control.command_timeout applies).")
      .def("step", &PyBatch::step, py::arg("k") = 1, py::arg("threads") = 1,
           "Advances every world by k physics steps (threads > 1 splits the worlds over threads; the result "
           "is identical for any thread count). Releases the GIL.")
      .def("states", &PyBatch::states,
           "Dict of (S, V) arrays: x, y, yaw, u, v, r, depth, thrust, rudder, survival, energy, speed_cmd, "
           "heading_cmd, depth_cmd (float64); alive, cmd_stale, outside (bool); capacity, collisions, "
           "out_of_bounds (int32 counts).")
      .def("contacts", &PyBatch::contacts, py::arg("max_contacts") = py::none(), py::arg("trim") = false,
           "Sonar contacts, nearest first, K = max_contacts (default sensors.max_contacts). Dict: count, total "
           "(S, V) int32 (reported, held); vehicle, obstacle (S, V, K) int32 target index or -1; kind (S, V, "
           "K) uint8 CONTACT_*; range (to an obstacle's edge), bearing (absolute), x, y, radius, held_time "
           "(S, V, K) float64. Entries past count are zero / -1. When vehicles + obstacles <= 64 also held_set, "
           "classified_set, enemy_set (S, V) uint64: the targets of the reported contacts as bit sets (bit v "
           "vehicle v, bit V + o obstacle o), all of them, those classified, those classified enemy. trim=True: "
           "K is the most contacts any vehicle reports (at least 1), the same arrays cut to the slots used.")
      .def("events", &PyBatch::events, py::arg("clear") = true,
           "Events since the last call, as a structured array of EVENT_DTYPE (world, time, type, vehicle, "
           "other_vehicle, other_obstacle, x, y, value), world by world in time order. clear=False peeks.")
      .def("dropped_events", &PyBatch::droppedEvents,
           "(S,) int64: events not kept because a world's buffer (65536) was full since the last drain.")
      .def("coverage", &PyBatch::coverage,
           "(S, T, ny, nx) uint16 visit counts per team; row j covers y in [y_min + j c, y_min + (j+1) c).")
      .def("coverage_view", &PyBatch::coverageView,
           "(S, T, ny, nx) uint16 visit counts as coverage() gives them, without a copy: a read-only view of the "
           "batch's own counts, which the next step, strike or reset changes (copy it to keep it).")
      .def("coverage_fractions", &PyBatch::coverageFractions,
           "(covered, overlap), each (S, T) float64: fraction of cells visited at least once, and fraction "
           "of the visited cells visited more than once.")
      .def("comms", &PyBatch::comms, "(S, V, V) bool: both alive and within sensors.comms_range.")
      .def("strike", &PyBatch::strike, py::arg("targets"),
           "targets: (S, V) int array, the vehicle index each vehicle strikes now or -1. Returns (S, V) int32 "
           "STRIKE_* results (STRIKE_NONE where no strike was asked). Strikes are resolved world by world, "
           "vehicle by vehicle, in index order.")
      .def("lose", &PyBatch::lose, py::arg("which"),
           "which: (S, V) bool, the vehicles lost now (a failure, not a strike): each is disabled as a "
           "destroyed vehicle is, with a DESTROYED event (other_vehicle -1). Returns (S, V) bool: lost now "
           "(False where it was already disabled).")
      .def("reset", &PyBatch::reset, py::arg("seeds") = py::none(),
           "Restarts every world at time 0 with new random initial conditions: the given seeds (one per "
           "world) or the current ones.");
}
