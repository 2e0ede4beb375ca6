// fleet_sim: the ROS face of the fleet simulator. Loads a scenario (~scenario),
// steps one auv::World at its physics step paced to ~real_time_factor, and
// publishes /clock (sim time), per-vehicle odometry, contacts and status, the
// fleet state, events, coverage grids, RViz markers and each vehicle's pose on
// tf (map -> <v>/base_link). Subscribes to each vehicle's <v>/cmd; serves
// fleet/strike (a strike decided by the world's engagement rules) and ~reset.
// Topic and service names are relative, resolved in the node's namespace (at
// the root: /<v>/odom, /fleet/state, /tf, ...), so <group ns> and remaps
// apply; /clock is global. See README.md of this package for topics and
// parameters.
#include <geometry_msgs/Pose2D.h>
#include <nav_msgs/OccupancyGrid.h>
#include <nav_msgs/Odometry.h>
#include <ros/ros.h>
#include <rosgraph_msgs/Clock.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <tf2_msgs/TFMessage.h>
#include <visualization_msgs/MarkerArray.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <unordered_map>
#include <vector>

#include "auv_dynamics_cpp/ContactArray.h"
#include "auv_dynamics_cpp/FleetState.h"
#include "auv_dynamics_cpp/Reset.h"
#include "auv_dynamics_cpp/Strike.h"
#include "auv_dynamics_cpp/VehicleCommand.h"
#include "auv_dynamics_cpp/VehicleStatus.h"
#include "auv_dynamics_cpp/WorldEvent.h"
#include "auv_dynamics_cpp/world.hpp"

namespace {

using Clock = std::chrono::steady_clock;

double cpuSeconds() {
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  return ru.ru_utime.tv_sec + ru.ru_stime.tv_sec + 1e-6 * (ru.ru_utime.tv_usec + ru.ru_stime.tv_usec);
}

// Number of physics steps between two publications at `rate_hz` (sim time);
// 0 disables the publication.
int everyFor(double rate_hz, double dt) {
  if (rate_hz <= 0.0) return 0;
  return std::max(1, static_cast<int>(std::lround(1.0 / (rate_hz * dt))));
}

// A decimal seed of up to 64 bits into `seed`; a negative one leaves `seed` as it is.
bool parseSeed(const std::string& text, std::uint64_t& seed) {
  if (text.empty()) return false;
  const bool negative = text[0] == '-';
  const std::string digits = negative ? text.substr(1) : text;
  if (digits.empty() || digits.find_first_not_of("0123456789") != std::string::npos) return false;
  if (negative) return true;
  errno = 0;
  const unsigned long long value = std::strtoull(digits.c_str(), nullptr, 10);
  if (errno == ERANGE) return false;
  seed = static_cast<std::uint64_t>(value);
  return true;
}

class FleetSim {
 public:
  FleetSim(ros::NodeHandle& nh, ros::NodeHandle& pnh, std::shared_ptr<const auv::Scenario> sc, std::uint64_t seed,
           const auv::WorldOptions& options)
      : nh_(nh), sc_(std::move(sc)), world_(sc_, seed, options) {
    pnh.param("real_time_factor", rtf_, 1.0);
    pnh.param("frame_id", frame_, std::string("map"));
    double odom_rate, contacts_rate, status_rate, state_rate, coverage_rate, markers_rate, tf_rate;
    pnh.param("odom_rate", odom_rate, 20.0);
    pnh.param("tf_rate", tf_rate, 20.0);
    pnh.param("contacts_rate", contacts_rate, 10.0);
    pnh.param("status_rate", status_rate, 2.0);
    pnh.param("state_rate", state_rate, 10.0);
    pnh.param("coverage_rate", coverage_rate, 1.0);
    pnh.param("markers_rate", markers_rate, 2.0);
    pnh.param("report_period", report_period_, 10.0);
    pnh.param("max_lag", max_lag_, 1.0);
    pnh.param("catchup_factor", catchup_, 2.0);
    // ~wait_for_teams: names of teams (space or comma separated) whose every vehicle's <v>/cmd
    // must have a publisher (its executive is up, tree loaded) before sim time starts, so that a
    // closed loop ticks from t = 0 as a rollout does; ~wait_timeout s of wall time at most.
    std::string wait_teams;
    pnh.param("wait_for_teams", wait_teams, std::string());
    pnh.param("wait_timeout", wait_timeout_, 60.0);
    for (char& c : wait_teams)
      if (c == ',') c = ' ';
    std::istringstream words(wait_teams);
    for (std::string team; words >> team;) {
      if (std::find(sc_->teams.begin(), sc_->teams.end(), team) == sc_->teams.end())
        throw std::runtime_error("~wait_for_teams: '" + team + "' is not a team of the scenario");
      wait_teams_.push_back(team);
    }
    if (catchup_ < 1.0) catchup_ = 1.0;
    const double dt = world_.dt();
    odom_every_ = everyFor(odom_rate, dt);
    contacts_every_ = everyFor(contacts_rate, dt);
    status_every_ = everyFor(status_rate, dt);
    state_every_ = everyFor(state_rate, dt);
    coverage_every_ = everyFor(coverage_rate, dt);
    markers_every_ = everyFor(markers_rate, dt);
    tf_every_ = everyFor(tf_rate, dt);

    clock_pub_ = nh_.advertise<rosgraph_msgs::Clock>("/clock", 10);
    was_stale_.assign(world_.vehicleCount(), 0);
    const int nv = world_.vehicleCount();
    for (int i = 0; i < nv; ++i) {
      const std::string& name = sc_->vehicles[i].name;
      odom_pub_.push_back(nh_.advertise<nav_msgs::Odometry>(name + "/odom", 10));
      contacts_pub_.push_back(nh_.advertise<auv_dynamics_cpp::ContactArray>(name + "/contacts", 10));
      status_pub_.push_back(nh_.advertise<auv_dynamics_cpp::VehicleStatus>(name + "/status", 10));
      cmd_sub_.push_back(nh_.subscribe<auv_dynamics_cpp::VehicleCommand>(
          name + "/cmd", 10, [this, i](const auv_dynamics_cpp::VehicleCommand::ConstPtr& m) { onCommand(i, *m); }));
    }
    state_pub_ = nh_.advertise<auv_dynamics_cpp::FleetState>("fleet/state", 10);
    events_pub_ = nh_.advertise<auv_dynamics_cpp::WorldEvent>("fleet/events", 1000);
    coverage_pub_ = nh_.advertise<nav_msgs::OccupancyGrid>("fleet/coverage", 1, true);
    for (const auto& t : sc_->teams)
      team_coverage_pub_.push_back(nh_.advertise<nav_msgs::OccupancyGrid>("fleet/coverage/" + t, 1, true));
    markers_pub_ = nh_.advertise<visualization_msgs::MarkerArray>("fleet/markers", 1, true);
    tf_pub_ = nh_.advertise<tf2_msgs::TFMessage>("tf", 10);
    reset_srv_ = pnh.advertiseService("reset", &FleetSim::onReset, this);
    for (int i = 0; i < nv; ++i) index_of_[sc_->vehicles[i].name] = i;
    strike_srv_ = nh_.advertiseService("fleet/strike", &FleetSim::onStrike, this);
    ROS_INFO("fleet_sim: scenario '%s' (%s), %d vehicles, dt %.3f s, seed %llu, real-time factor %s", sc_->name.c_str(),
             sc_->file.c_str(), nv, dt, static_cast<unsigned long long>(world_.seed()),
             rtf_ > 0.0 ? std::to_string(rtf_).c_str() : "as fast as possible");
  }

  // Holds sim time at its start until every vehicle of ~wait_for_teams has a command publisher.
  void waitForCommanders() {
    if (wait_teams_.empty()) return;
    const auto start = Clock::now();
    auto last_publish = start - std::chrono::seconds(1);
    while (ros::ok()) {
      ros::spinOnce();
      bool ready = true;
      for (int i = 0; i < world_.vehicleCount(); ++i)
        if (std::find(wait_teams_.begin(), wait_teams_.end(), sc_->vehicles[i].team) != wait_teams_.end() &&
            cmd_sub_[i].getNumPublishers() == 0)
          ready = false;
      const double waited = std::chrono::duration<double>(Clock::now() - start).count();
      if (ready) {
        ROS_INFO("fleet_sim: every vehicle of the awaited teams has a commander after %.1f s wall: starting", waited);
        return;
      }
      if (waited > wait_timeout_) {
        ROS_WARN("fleet_sim: still no commander for some vehicle after %.0f s wall: starting anyway", waited);
        return;
      }
      if (Clock::now() - last_publish > std::chrono::milliseconds(200)) {  // keep the start state visible
        publishClock();
        publishAll(true);
        last_publish = Clock::now();
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }

  void run() {
    publishClock();
    publishAll(true);
    waitForCommanders();
    auto wall0 = Clock::now();
    double sim0 = world_.time();
    const double cpu0 = cpuSeconds();
    const auto start_wall = wall0;
    const double start_sim = rosTime();
    auto last_report = wall0;
    double report_sim = rosTime();
    double report_cpu = cpu0;
    // Pacing. Sim time follows wall time times the factor. When behind (the
    // host stalled us) the node catches up, but no faster than catchup_factor
    // times the requested rate (a token bucket of sim time, at most kBurst
    // sim seconds, or 2 ms of wall time at high factors, at once), so that sim
    // time never leaps past the clients' commands, each held for only 1 s of
    // sim time.
    constexpr double kBurst = 0.1;  // s of sim time
    const double dt = world_.dt();
    const double bucket = std::max(std::max(kBurst, 2.0 * dt), 0.002 * rtf_);
    double tokens = bucket;
    auto last_fill = wall0;
    while (ros::ok()) {
      ros::spinOnce();
      if (rebase_) {  // after a reset: restart the pacing schedule
        wall0 = Clock::now();
        sim0 = world_.time();
        rebase_ = false;
      }
      int n = 1;
      if (rtf_ > 0.0) {
        const auto now = Clock::now();
        tokens = std::min(bucket, tokens + catchup_ * rtf_ * std::chrono::duration<double>(now - last_fill).count());
        last_fill = now;
        double target = sim0 + rtf_ * std::chrono::duration<double>(now - wall0).count();
        if (target - world_.time() > max_lag_ * rtf_) {
          // More than max_lag wall seconds behind: give up on that time.
          ++behind_;
          wall0 = now;
          sim0 = target = world_.time();
          ROS_WARN_THROTTLE(10.0, "fleet_sim: cannot keep up with real-time factor %.2f (%ld times so far)", rtf_,
                            behind_);
        }
        const int due = static_cast<int>(std::floor((target - world_.time()) / dt + 1e-9));
        n = std::min(due, static_cast<int>(std::floor(tokens / dt + 1e-9)));
        if (n <= 0) {
          const double wait = std::max((world_.time() + dt - target) / rtf_, (dt - tokens) / (catchup_ * rtf_));
          std::this_thread::sleep_for(std::chrono::duration<double>(std::min(std::max(wait, 0.0), 0.005)));
          continue;
        }
        tokens -= n * dt;
      }
      for (int k = 0; k < n; ++k) {
        world_.step();
        noteStale();
        publishClock();
        publishAll(false);
      }
      const auto now = Clock::now();
      const double since = std::chrono::duration<double>(now - last_report).count();
      if (report_period_ > 0.0 && since >= report_period_) {
        const double cpu = cpuSeconds();
        ROS_INFO("fleet_sim: t=%.1f s, real-time factor %.2f over the last %.1f s wall, cpu %.0f %%", world_.time(),
                 (rosTime() - report_sim) / since, since, 100.0 * (cpu - report_cpu) / since);
        last_report = now;
        report_sim = rosTime();
        report_cpu = cpu;
      }
    }
    // rosconsole is gone once the node is shut down: plain stdout.
    const double wall = std::chrono::duration<double>(Clock::now() - start_wall).count();
    if (wall > 0.0) {
      std::printf("fleet_sim: %.1f s sim in %.1f s wall: real-time factor %.2f, cpu %.0f %%, %ld times behind\n",
                  rosTime() - start_sim, wall, (rosTime() - start_sim) / wall, 100.0 * (cpuSeconds() - cpu0) / wall,
                  behind_);
      std::fflush(stdout);
    }
  }

  // Logs each vehicle whose command hold limit has just expired.
  void noteStale() {
    for (int i = 0; i < world_.vehicleCount(); ++i) {
      const bool st = world_.vehicle(i).cmd_stale;
      if (st && !was_stale_[i])
        ROS_INFO("fleet_sim: %s: no command for %.1f s (sim), stopping it", sc_->vehicles[i].name.c_str(),
                 sc_->control.command_timeout);
      was_stale_[i] = st;
    }
  }

 private:
  // ROS time is monotonic across resets: the scenario restarts at 0 but the
  // published clock continues.
  double rosTime() const { return time_offset_ + world_.time(); }
  ros::Time stamp() const { return ros::Time(rosTime()); }

  void onCommand(int i, const auv_dynamics_cpp::VehicleCommand& m) {
    if (!std::isfinite(m.speed) || !std::isfinite(m.heading) || !std::isfinite(m.depth)) {
      ROS_WARN_THROTTLE(5.0, "fleet_sim: ignoring a non-finite command for %s", sc_->vehicles[i].name.c_str());
      return;
    }
    world_.setCommand(i, m.speed, m.heading, m.depth);
  }

  bool onReset(auv_dynamics_cpp::Reset::Request& req, auv_dynamics_cpp::Reset::Response& res) {
    const std::uint64_t seed = req.seed < 0 ? world_.seed() + 1 : static_cast<std::uint64_t>(req.seed);
    time_offset_ += world_.time() + world_.dt();
    world_.reset(seed);
    rebase_ = true;
    res.success = true;
    res.seed = seed;
    res.message = "scenario '" + sc_->name + "' restarted with seed " + std::to_string(seed);
    ROS_INFO("fleet_sim: %s", res.message.c_str());
    publishClock();
    publishAll(true);
    return true;
  }

  // Served from ros::spinOnce() in run(), between physics steps: the strike
  // happens at the current sim time, and its events go out with the next step.
  bool onStrike(auv_dynamics_cpp::Strike::Request& req, auv_dynamics_cpp::Strike::Response& res) {
    const auto shooter = index_of_.find(req.shooter);
    const auto target = index_of_.find(req.target);
    if (shooter == index_of_.end() || target == index_of_.end()) {
      ROS_WARN_THROTTLE(5.0, "fleet_sim: strike request %s -> %s names an unknown vehicle", req.shooter.c_str(),
                        req.target.c_str());
      res.result = auv::kStrikeInvalidTarget;
      return true;
    }
    res.result = static_cast<std::int8_t>(world_.strike(shooter->second, target->second));
    ROS_DEBUG("fleet_sim: strike %s -> %s at t=%.2f: %d", req.shooter.c_str(), req.target.c_str(), world_.time(),
              res.result);
    return true;
  }

  void publishClock() {
    rosgraph_msgs::Clock c;
    c.clock = stamp();
    clock_pub_.publish(c);
  }

  static bool due(int every, std::int64_t step) { return every > 0 && step % every == 0; }

  void publishAll(bool force) {
    const std::int64_t k = world_.stepCount();
    publishEvents();
    if (force || due(odom_every_, k)) publishOdom();
    if (force || due(contacts_every_, k)) publishContacts();
    if (force || due(status_every_, k)) publishStatus();
    if (force || due(state_every_, k)) publishState();
    if (force || due(coverage_every_, k)) publishCoverage();
    if (force || due(markers_every_, k)) publishMarkers();
    if (force || due(tf_every_, k)) publishTf();
  }

  // map -> <v>/base_link for every vehicle, in one message (the frames of the odometry).
  void publishTf() {
    if (tf_pub_.getNumSubscribers() == 0) return;
    const ros::Time t = stamp();
    tf2_msgs::TFMessage m;
    m.transforms.resize(world_.vehicleCount());
    for (int i = 0; i < world_.vehicleCount(); ++i) {
      const auv::VehicleState& v = world_.vehicle(i);
      auto& tr = m.transforms[i];
      tr.header.stamp = t;
      tr.header.frame_id = frame_;
      tr.child_frame_id = sc_->vehicles[i].name + "/base_link";
      tr.transform.translation.x = v.dyn.x;
      tr.transform.translation.y = v.dyn.y;
      tr.transform.translation.z = -v.dyn.depth;
      tr.transform.rotation.z = std::sin(0.5 * v.dyn.yaw);
      tr.transform.rotation.w = std::cos(0.5 * v.dyn.yaw);
    }
    tf_pub_.publish(m);
  }

  std::string targetName(int vehicle, int obstacle) const {
    if (vehicle >= 0) return sc_->vehicles[vehicle].name;
    if (obstacle >= 0) return "obstacle_" + std::to_string(obstacle);
    return "";
  }

  void publishEvents() {
    const auto& ev = world_.events();
    if (ev.empty()) return;
    for (const auv::Event& e : ev) {
      auv_dynamics_cpp::WorldEvent m;
      m.header.stamp = ros::Time(time_offset_ + e.time);
      m.header.frame_id = frame_;
      m.type = e.type;
      m.vehicle = e.vehicle >= 0 ? sc_->vehicles[e.vehicle].name : "";
      m.other = targetName(e.other_vehicle, e.other_obstacle);
      m.x = e.x;
      m.y = e.y;
      m.value = e.value;
      events_pub_.publish(m);
    }
    world_.clearEvents();
  }

  void publishOdom() {
    const ros::Time t = stamp();
    for (int i = 0; i < world_.vehicleCount(); ++i) {
      if (odom_pub_[i].getNumSubscribers() == 0) continue;
      const auv::VehicleState& v = world_.vehicle(i);
      nav_msgs::Odometry o;
      o.header.stamp = t;
      o.header.frame_id = frame_;
      o.child_frame_id = sc_->vehicles[i].name + "/base_link";
      o.pose.pose.position.x = v.dyn.x;
      o.pose.pose.position.y = v.dyn.y;
      o.pose.pose.position.z = -v.dyn.depth;
      o.pose.pose.orientation.z = std::sin(0.5 * v.dyn.yaw);
      o.pose.pose.orientation.w = std::cos(0.5 * v.dyn.yaw);
      o.twist.twist.linear.x = v.dyn.u;
      o.twist.twist.linear.y = v.dyn.v;
      o.twist.twist.angular.z = v.dyn.r;
      odom_pub_[i].publish(o);
    }
  }

  void publishContacts() {
    const ros::Time t = stamp();
    const int K = sc_->sensors.max_contacts;
    buf_.resize(K);
    for (int i = 0; i < world_.vehicleCount(); ++i) {
      if (contacts_pub_[i].getNumSubscribers() == 0) continue;
      auv_dynamics_cpp::ContactArray a;
      a.header.stamp = t;
      a.header.frame_id = frame_;
      const int n = world_.contacts(i, buf_.data(), K);
      a.contacts.resize(n);
      for (int c = 0; c < n; ++c) {
        const auv::Contact& s = buf_[c];
        auto& m = a.contacts[c];
        m.id = targetName(s.vehicle, s.obstacle);
        m.kind = s.kind;
        m.range = s.range;
        m.bearing = s.bearing;
        m.x = s.x;
        m.y = s.y;
        m.radius = s.radius;
        m.held_time = s.held_time;
      }
      contacts_pub_[i].publish(a);
    }
  }

  auv_dynamics_cpp::VehicleStatus statusOf(int i, const ros::Time& t) const {
    const auv::VehicleState& v = world_.vehicle(i);
    auv_dynamics_cpp::VehicleStatus s;
    s.header.stamp = t;
    s.name = sc_->vehicles[i].name;
    s.team = sc_->vehicles[i].team;
    s.alive = v.alive;
    s.survival_probability = v.survival;
    s.capacity = static_cast<std::uint32_t>(std::max(0, v.capacity));
    s.energy = v.energy;
    return s;
  }

  void publishStatus() {
    const ros::Time t = stamp();
    for (int i = 0; i < world_.vehicleCount(); ++i) status_pub_[i].publish(statusOf(i, t));
  }

  void publishState() {
    if (state_pub_.getNumSubscribers() == 0) return;
    const ros::Time t = stamp();
    auv_dynamics_cpp::FleetState f;
    f.header.stamp = t;
    f.header.frame_id = frame_;
    for (int i = 0; i < world_.vehicleCount(); ++i) {
      const auv::VehicleState& v = world_.vehicle(i);
      f.names.push_back(sc_->vehicles[i].name);
      geometry_msgs::Pose2D p;
      p.x = v.dyn.x;
      p.y = v.dyn.y;
      p.theta = v.dyn.yaw;
      f.poses.push_back(p);
      f.speeds.push_back(v.dyn.u);
      f.statuses.push_back(statusOf(i, t));
    }
    for (int k = 0; k < world_.teamCount(); ++k) {
      f.teams.push_back(sc_->teams[k]);
      f.coverage.push_back(world_.coverage(k).coveredFraction());
    }
    state_pub_.publish(f);
  }

  nav_msgs::OccupancyGrid gridHeader(const auv::CoverageGrid& g, const ros::Time& t) const {
    nav_msgs::OccupancyGrid m;
    m.header.stamp = t;
    m.header.frame_id = frame_;
    m.info.map_load_time = t;
    m.info.resolution = static_cast<float>(g.cellSize());
    m.info.width = g.nx();
    m.info.height = g.ny();
    m.info.origin.position.x = g.xMin();
    m.info.origin.position.y = g.yMin();
    m.info.origin.orientation.w = 1.0;
    return m;
  }

  void publishCoverage() {
    const ros::Time t = stamp();
    const auv::CoverageGrid& g0 = world_.coverage(0);
    const bool all_wanted = coverage_pub_.getNumSubscribers() > 0;
    nav_msgs::OccupancyGrid all;
    std::vector<int> sum;
    if (all_wanted) {
      all = gridHeader(g0, t);
      sum.assign(g0.cells(), 0);
    }
    for (int k = 0; k < world_.teamCount(); ++k) {
      const auv::CoverageGrid& g = world_.coverage(k);
      const auto& c = g.counts();
      if (all_wanted)
        for (std::size_t q = 0; q < c.size(); ++q) sum[q] += c[q];
      if (team_coverage_pub_[k].getNumSubscribers() == 0) continue;
      nav_msgs::OccupancyGrid m = gridHeader(g, t);
      m.data.resize(c.size());
      for (std::size_t q = 0; q < c.size(); ++q) m.data[q] = static_cast<std::int8_t>(std::min<int>(c[q], 100));
      team_coverage_pub_[k].publish(m);
    }
    if (!all_wanted) return;
    all.data.resize(sum.size());
    for (std::size_t q = 0; q < sum.size(); ++q) all.data[q] = static_cast<std::int8_t>(std::min(sum[q], 100));
    coverage_pub_.publish(all);
  }

  void publishMarkers() {
    if (markers_pub_.getNumSubscribers() == 0) return;
    const ros::Time t = stamp();
    visualization_msgs::MarkerArray arr;
    auto base = [&](const std::string& ns, int id, int type) {
      visualization_msgs::Marker m;
      m.header.stamp = t;
      m.header.frame_id = frame_;
      m.ns = ns;
      m.id = id;
      m.type = type;
      m.action = visualization_msgs::Marker::ADD;
      m.pose.orientation.w = 1.0;
      m.color.a = 1.0;
      return m;
    };
    for (int i = 0; i < world_.vehicleCount(); ++i) {
      const auv::VehicleState& v = world_.vehicle(i);
      const std::string& team = sc_->vehicles[i].team;
      auto m = base("vehicles", i, visualization_msgs::Marker::ARROW);
      m.pose.position.x = v.dyn.x;
      m.pose.position.y = v.dyn.y;
      m.pose.position.z = -v.dyn.depth;
      m.pose.orientation.z = std::sin(0.5 * v.dyn.yaw);
      m.pose.orientation.w = std::cos(0.5 * v.dyn.yaw);
      m.scale.x = 20.0;
      m.scale.y = 6.0;
      m.scale.z = 6.0;
      if (!v.alive) {
        m.color.r = m.color.g = m.color.b = 0.3f;
      } else if (team == "red") {
        m.color.r = 0.9f;
        m.color.g = 0.1f;
        m.color.b = 0.1f;
      } else if (team == "blue") {
        m.color.r = 0.1f;
        m.color.g = 0.3f;
        m.color.b = 0.9f;
      } else {
        m.color.r = m.color.g = 0.8f;
        m.color.b = 0.2f;
      }
      arr.markers.push_back(m);
      auto label = base("labels", i, visualization_msgs::Marker::TEXT_VIEW_FACING);
      label.pose.position.x = v.dyn.x;
      label.pose.position.y = v.dyn.y + 15.0;
      label.scale.z = 12.0;
      label.color.r = label.color.g = label.color.b = 1.0f;
      label.text = sc_->vehicles[i].name + (v.alive ? "" : " (disabled)");
      arr.markers.push_back(label);
    }
    // Each vehicle's recent track (the last kTrailPoints marker periods) and what its sonar holds.
    constexpr std::size_t kTrailPoints = 240;
    trails_.resize(world_.vehicleCount());
    const int K = sc_->sensors.max_contacts;
    buf_.resize(K);
    for (int i = 0; i < world_.vehicleCount(); ++i) {
      const auv::VehicleState& v = world_.vehicle(i);
      auto& trail = trails_[i];
      geometry_msgs::Point here;
      here.x = v.dyn.x;
      here.y = v.dyn.y;
      here.z = -v.dyn.depth;
      trail.push_back(here);
      if (trail.size() > kTrailPoints) trail.erase(trail.begin());
      auto path = base("paths", i, visualization_msgs::Marker::LINE_STRIP);
      path.scale.x = 2.0;
      path.color = arr.markers[2 * i].color;
      path.color.a = 0.8f;
      path.points.assign(trail.begin(), trail.end());
      if (path.points.size() >= 2) arr.markers.push_back(path);
      auto held = base("contacts", i, visualization_msgs::Marker::SPHERE_LIST);
      held.scale.x = held.scale.y = held.scale.z = 12.0;
      held.color.r = 1.0f;
      held.color.g = 0.85f;
      held.color.b = 0.0f;
      held.color.a = 0.7f;
      const int n = world_.contacts(i, buf_.data(), K);
      for (int c = 0; c < n; ++c) {
        geometry_msgs::Point p;
        p.x = buf_[c].x;
        p.y = buf_[c].y;
        held.points.push_back(p);
      }
      held.action = held.points.empty() ? visualization_msgs::Marker::DELETE : visualization_msgs::Marker::ADD;
      arr.markers.push_back(held);
    }
    const auto& obs = world_.obstacles();
    for (std::size_t k = 0; k < obs.size(); ++k) {
      auto m = base("obstacles", static_cast<int>(k), visualization_msgs::Marker::CYLINDER);
      m.pose.position.x = obs[k].x;
      m.pose.position.y = obs[k].y;
      m.scale.x = m.scale.y = 2.0 * obs[k].radius;
      m.scale.z = 5.0;
      m.color.r = 0.5f;
      m.color.g = 0.4f;
      m.color.b = 0.3f;
      arr.markers.push_back(m);
    }
    auto area = base("area", 0, visualization_msgs::Marker::LINE_STRIP);
    area.scale.x = 3.0;
    area.color.r = area.color.g = area.color.b = 0.8f;
    const auv::Area& a = sc_->area;
    const double xs[] = {a.x_min, a.x_max, a.x_max, a.x_min, a.x_min};
    const double ys[] = {a.y_min, a.y_min, a.y_max, a.y_max, a.y_min};
    for (int q = 0; q < 5; ++q) {
      geometry_msgs::Point p;
      p.x = xs[q];
      p.y = ys[q];
      area.points.push_back(p);
    }
    arr.markers.push_back(area);
    markers_pub_.publish(arr);
  }

  ros::NodeHandle& nh_;
  std::shared_ptr<const auv::Scenario> sc_;
  auv::World world_;
  double rtf_ = 1.0;
  std::string frame_;
  double report_period_ = 10.0;
  int odom_every_ = 1, contacts_every_ = 1, status_every_ = 1, state_every_ = 1, coverage_every_ = 1,
      markers_every_ = 1, tf_every_ = 1;
  double time_offset_ = 0.0;
  bool rebase_ = false;
  long behind_ = 0;
  double max_lag_ = 1.0;
  double catchup_ = 2.0;
  std::vector<std::string> wait_teams_;
  double wait_timeout_ = 60.0;
  std::vector<auv::Contact> buf_;
  std::vector<std::vector<geometry_msgs::Point>> trails_;
  std::vector<char> was_stale_;
  ros::Publisher clock_pub_, state_pub_, events_pub_, coverage_pub_, markers_pub_, tf_pub_;
  std::vector<ros::Publisher> odom_pub_, contacts_pub_, status_pub_, team_coverage_pub_;
  std::vector<ros::Subscriber> cmd_sub_;
  ros::ServiceServer reset_srv_, strike_srv_;
  std::unordered_map<std::string, int> index_of_;
};

}  // namespace

int main(int argc, char** argv) {
  ros::init(argc, argv, "fleet_sim");
  prctl(PR_SET_TIMERSLACK, 1UL);  // 1 ns: short pacing sleeps end on time
  ros::NodeHandle nh, pnh("~");
  std::string path;
  if (!pnh.getParam("scenario", path) || path.empty()) {
    ROS_FATAL("fleet_sim: the ~scenario parameter (path of a scenario YAML file) is required");
    return 2;
  }
  std::shared_ptr<const auv::Scenario> sc;
  try {
    sc = std::make_shared<const auv::Scenario>(auv::loadScenario(path));
    // ~seed: the world seed, an int or (for the full 64 bits, as the rollouts derive them) a
    // decimal string; negative or absent: the scenario's seed.
    std::uint64_t seed = sc->seed;
    std::string seed_text;
    int seed_int = -1;
    if (pnh.getParam("seed", seed_text)) {
      if (!parseSeed(seed_text, seed)) {
        ROS_FATAL("fleet_sim: ~seed must be an integer of at most 64 bits (negative: the scenario's), not '%s'",
                  seed_text.c_str());
        return 2;
      }
    } else if (pnh.getParam("seed", seed_int) && seed_int >= 0) {
      seed = static_cast<std::uint64_t>(seed_int);
    }
    // ~dt: the physics step (s); <= 0 or absent: the scenario's dt. The rollouts step at the
    // mission's physics_dt; scripts/run_mission.sh passes that, so both integrate alike.
    auv::WorldOptions options;
    pnh.param("dt", options.dt, 0.0);
    FleetSim sim(nh, pnh, sc, seed, options);
    sim.run();
  } catch (const auv::ScenarioError& e) {
    ROS_FATAL("fleet_sim: bad scenario: %s", e.what());
    return 1;
  } catch (const std::exception& e) {
    ROS_FATAL("fleet_sim: %s", e.what());
    return 1;
  }
  return 0;
}
