// World tests: closed-loop step responses with the default gains and periods,
// heading wrap-around, sonar classification, strikes, collisions,
// out-of-bounds, command hold limit, coverage and seeded determinism.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>
#include <sstream>
#include <utility>
#include <vector>

#include "auv_dynamics_cpp/batch.hpp"
#include "auv_dynamics_cpp/world.hpp"

using namespace auv;

namespace {

// A scenario with the given vehicles (yaml list items for team red and blue)
// in a 4 km square, no obstacles unless given.
std::shared_ptr<const Scenario> makeScenario(const std::string& red, const std::string& blue = "",
                                             const std::string& extra = "") {
  std::ostringstream y;
  y << "name: unit\ntime_budget: 600\ndt: 0.02\n"
    << "area: {x_min: -2000, x_max: 2000, y_min: -2000, y_max: 2000}\n"
    << extra << "teams:\n  red:\n    vehicles:\n"
    << red;
  if (!blue.empty()) y << "  blue:\n    vehicles:\n" << blue;
  return std::make_shared<const Scenario>(parseScenario(y.str(), "unit.yaml"));
}

struct StepResult {
  double overshoot_pct = 0.0;  // peak beyond the target, % of the step
  double settling = 0.0;       // last time the response was outside 5 % of the step
};

StepResult speedStep(double u0, double u1, double seconds = 80.0) {
  auto sc = makeScenario("      - {start: [0, 0, 0], speed: " + std::to_string(u0) + "}\n", "",
                         "control: {command_timeout: 0}\n");
  World w(sc, 1);
  w.setCommand(0, u0, 0.0, 0.0);
  w.step(static_cast<int>(20.0 / w.dt()));  // settle at u0
  const double t0 = w.time();
  w.setCommand(0, u1, 0.0, 0.0);
  StepResult r;
  double peak = 0.0;
  const double amp = u1 - u0;
  const int n = static_cast<int>(seconds / w.dt());
  for (int k = 0; k < n; ++k) {
    w.step();
    const double rel = (w.vehicle(0).dyn.u - u0) / amp;
    peak = std::max(peak, rel);
    if (std::fabs(w.vehicle(0).dyn.u - u1) > 0.05 * std::fabs(amp)) r.settling = w.time() - t0;
  }
  r.overshoot_pct = 100.0 * (peak - 1.0);
  return r;
}

struct HeadingRun {
  StepResult step;
  std::vector<double> yaw, rudder_cmd;
};

HeadingRun headingStep(double from_deg, double to_deg, double speed = 1.5, double seconds = 60.0) {
  std::ostringstream v;
  v << "      - {start: [0, 0, " << deg2rad(from_deg) << "], speed: " << speed << "}\n";
  auto sc = makeScenario(v.str(), "", "control: {command_timeout: 0}\n");
  World w(sc, 1);
  const double target = deg2rad(to_deg);
  w.setCommand(0, speed, target, 0.0);
  HeadingRun out;
  const double amp = std::fabs(wrapAngle(target - deg2rad(from_deg)));
  double peak_beyond = 0.0;
  const double dir = wrapAngle(target - deg2rad(from_deg)) > 0 ? 1.0 : -1.0;
  const int n = static_cast<int>(seconds / w.dt());
  for (int k = 0; k < n; ++k) {
    w.step();
    const double e = wrapAngle(target - w.vehicle(0).dyn.yaw);  // remaining turn
    peak_beyond = std::max(peak_beyond, -dir * e);
    if (std::fabs(e) > 0.05 * amp) out.step.settling = w.time();
    out.yaw.push_back(w.vehicle(0).dyn.yaw);
    out.rudder_cmd.push_back(w.vehicle(0).rudder_cmd);
  }
  out.step.overshoot_pct = 100.0 * peak_beyond / amp;
  return out;
}

}  // namespace

// Documented in scenarios/FORMAT.md ("Controller"): speed loop at 0.4 s,
// heading loop at 0.04 s with a 1.75 s yaw-rate lead, paper gains. Each row:
// from, to, largest overshoot (%), largest 5 % settling time (s).
TEST(ClosedLoop, SpeedStepResponses) {
  const double steps[][4] = {// Large steps: thrust saturates, the stored saturated output prevents wind-up.
                             {0.0, 1.5, 1.5, 8.0},
                             {1.0, 2.0, 1.5, 8.0},
                             {1.5, 0.5, 1.5, 8.0},
                             {0.0, 2.4, 1.5, 14.0},
                             // Small steps in the linear range: the paper gains overshoot more at low speed.
                             {1.0, 1.2, 27.0, 11.0},
                             {1.5, 1.6, 20.0, 11.0},
                             {2.0, 2.2, 12.0, 11.0},
                             {0.5, 1.0, 33.0, 11.0},
                             {0.5, 0.6, 38.0, 11.0}};
  for (const auto& s : steps) {
    const StepResult r = speedStep(s[0], s[1]);
    std::printf("speed step %.1f -> %.1f m/s: overshoot %.1f %%, settling (5 %%) %.1f s\n", s[0], s[1], r.overshoot_pct,
                r.settling);
    EXPECT_LE(r.overshoot_pct, s[2]) << s[0] << " -> " << s[1];
    EXPECT_LE(r.settling, s[3]) << s[0] << " -> " << s[1];
  }
}

TEST(ClosedLoop, HeadingStepResponses) {
  const double steps[] = {10.0, 30.0, 90.0, 179.0};
  for (double deg : steps) {
    const HeadingRun h = headingStep(0.0, deg);
    std::printf("heading step %.0f deg at 1.5 m/s: overshoot %.1f %%, settling (5 %%) %.1f s\n", deg,
                h.step.overshoot_pct, h.step.settling);
    EXPECT_LE(h.step.overshoot_pct, 3.0) << deg;
    EXPECT_LE(h.step.settling, 18.0) << deg;
    // Holds the heading afterwards within 0.5 deg.
    for (std::size_t k = h.yaw.size() - 500; k < h.yaw.size(); ++k)
      EXPECT_LT(std::fabs(rad2deg(wrapAngle(deg2rad(deg) - h.yaw[k]))), 0.5);
  }
}

TEST(ClosedLoop, HeadingStepAcrossSpeeds) {
  for (double speed : {1.0, 2.0, 2.5}) {
    const HeadingRun h = headingStep(0.0, 30.0, speed);
    std::printf("heading step 30 deg at %.1f m/s: overshoot %.1f %%, settling (5 %%) %.1f s\n", speed,
                h.step.overshoot_pct, h.step.settling);
    EXPECT_LE(h.step.overshoot_pct, 3.0) << speed;
    EXPECT_LE(h.step.settling, 17.0) << speed;
  }
}

TEST(ClosedLoop, HeadingWrapTurnsShortWayWithoutKick) {
  // 350 -> 10 deg: a 20 deg left turn through north-east zero crossing...
  const HeadingRun wrap = headingStep(350.0, 10.0);
  // ...identical, rudder command for rudder command, to 0 -> 20 deg.
  const HeadingRun ref = headingStep(0.0, 20.0);
  ASSERT_EQ(wrap.rudder_cmd.size(), ref.rudder_cmd.size());
  double max_diff = 0.0;
  for (std::size_t k = 0; k < ref.rudder_cmd.size(); ++k)
    max_diff = std::max(max_diff, std::fabs(wrap.rudder_cmd[k] - ref.rudder_cmd[k]));
  EXPECT_LT(max_diff, 1e-4);  // a wrap kick would be of the order of the rudder limit
  // Short way: the heading stays between 345 and 25 deg, never swinging south.
  for (double y : wrap.yaw) {
    const double rel = rad2deg(wrapAngle(y - deg2rad(350.0)));
    EXPECT_GT(rel, -5.0);
    EXPECT_LT(rel, 35.0);
  }
  EXPECT_NEAR(rad2deg(wrapAngle(wrap.yaw.back() - deg2rad(10.0))), 0.0, 0.5);
  // The same across +-180 deg (where the stored yaw itself wraps).
  const HeadingRun south = headingStep(170.0, -170.0);
  max_diff = 0.0;
  for (std::size_t k = 0; k < ref.rudder_cmd.size(); ++k)
    max_diff = std::max(max_diff, std::fabs(south.rudder_cmd[k] - ref.rudder_cmd[k]));
  EXPECT_LT(max_diff, 1e-4);
}

TEST(World, CommandHeldAtMostTimeout) {
  auto sc = makeScenario("      - {start: [0, 0, 0], speed: 1.5}\n");
  World w(sc, 3);
  w.setCommand(0, 1.5, 0.0, 0.0);
  w.step(static_cast<int>(0.9 / w.dt()));
  EXPECT_DOUBLE_EQ(w.vehicle(0).speed_cmd, 1.5);
  EXPECT_FALSE(w.vehicle(0).cmd_stale);
  w.step(static_cast<int>(0.2 / w.dt()));
  EXPECT_TRUE(w.vehicle(0).cmd_stale);
  EXPECT_DOUBLE_EQ(w.vehicle(0).speed_cmd, 0.0);
  w.step(static_cast<int>(40.0 / w.dt()));
  EXPECT_LT(w.vehicle(0).dyn.u, 0.05);
  // A new command revives it.
  w.setCommand(0, 1.0, 0.0, 0.0);
  EXPECT_FALSE(w.vehicle(0).cmd_stale);
}

TEST(World, ClassificationAfterDwell) {
  auto sc = makeScenario("      - {start: [0, 0, 0]}\n      - {start: [50, 0, 0]}\n", "      - {start: [0, 100, 0]}\n",
                         "obstacles: [{x: -100, y: 0, radius: 20}]\n"
                         "sensors: {detection_prob_per_s: 1.0, classification_dwell: 5.0, sonar_range: 150}\n");
  World w(sc, 11);
  w.step(static_cast<int>(0.1 / w.dt()));  // first sonar update: everything acquired (p = 1)
  Contact c[8];
  int n = w.contacts(0, c, 8);
  ASSERT_EQ(n, 3);
  // Nearest first: friend at 50 m, obstacle edge at 80 m, enemy at 100 m.
  EXPECT_EQ(c[0].vehicle, 1);
  EXPECT_EQ(c[1].obstacle, 0);
  EXPECT_NEAR(c[1].range, 80.0, 1e-9);
  EXPECT_EQ(c[2].vehicle, 2);
  EXPECT_NEAR(c[2].bearing, kPi / 2, 1e-9);
  for (int k = 0; k < n; ++k) EXPECT_EQ(c[k].kind, kUnknown);
  w.step(static_cast<int>(4.8 / w.dt()));  // held 4.8 s
  n = w.contacts(0, c, 8);
  for (int k = 0; k < n; ++k) EXPECT_EQ(c[k].kind, kUnknown);
  w.step(static_cast<int>(0.2 / w.dt()));  // held 5.0 s
  n = w.contacts(0, c, 8);
  ASSERT_EQ(n, 3);
  EXPECT_EQ(c[0].kind, kFriend);
  EXPECT_EQ(c[1].kind, kObstacle);
  EXPECT_EQ(c[2].kind, kEnemy);
  EXPECT_NEAR(c[2].held_time, 5.0, 1e-5);
  int detections = 0, classifications = 0;
  for (const Event& e : w.events()) {
    if (e.vehicle != 0) continue;
    if (e.type == kDetection) ++detections;
    if (e.type == kClassification) {
      ++classifications;
      EXPECT_NEAR(e.time, 5.1, 1e-9);
    }
  }
  EXPECT_EQ(detections, 3);
  EXPECT_EQ(classifications, 3);
  // Only the nearest max_n are reported.
  EXPECT_EQ(w.contacts(0, c, 1), 1);
  EXPECT_EQ(c[0].vehicle, 1);
}

TEST(World, DetectionProbabilityPerSecond) {
  // With p = 0.5 per second, about half of the in-range contacts are
  // acquired within the first second.
  std::string red;
  for (int k = 0; k < 40; ++k) red += "      - {start: [" + std::to_string(k * 200) + ", 0, 0]}\n";
  std::string blue;
  for (int k = 0; k < 40; ++k) blue += "      - {start: [" + std::to_string(k * 200) + ", 100, 0]}\n";
  auto sc = std::make_shared<const Scenario>(
      parseScenario("name: p\ntime_budget: 10\narea: {x_min: -100, x_max: 8100, y_min: -100, y_max: 300}\n"
                    "sensors: {detection_prob_per_s: 0.5, sonar_range: 120}\nteams:\n  red:\n    vehicles:\n" +
                        red + "  blue:\n    vehicles:\n" + blue,
                    "p.yaml"));
  int acquired = 0;
  for (std::uint64_t seed = 0; seed < 10; ++seed) {
    World w(sc, seed);
    w.step(50);
    for (int i = 0; i < 40; ++i) acquired += w.contactCount(i);
  }
  EXPECT_NEAR(acquired / 400.0, 0.5, 0.08);
}

TEST(World, StrikeLowersSurvival) {
  auto sc = makeScenario("      - {start: [0, 0, 0]}\n", "      - {start: [20, 0, 0]}\n      - {start: [100, 0, 0]}\n",
                         "engagement: {strike_range: 30, hit_probability: 1.0, capacity: 3, damage: 0.5, "
                         "destroy_below: 0.3, reload_time: 2.0}\n");
  World w(sc, 5);
  EXPECT_EQ(w.strike(0, 2), kStrikeOutOfRange);
  EXPECT_EQ(w.vehicle(0).capacity, 3);
  EXPECT_EQ(w.strike(0, 1), kStrikeHit);
  EXPECT_DOUBLE_EQ(w.vehicle(1).survival, 0.5);
  EXPECT_EQ(w.vehicle(0).capacity, 2);
  EXPECT_EQ(w.strike(0, 1), kStrikeReloading);
  w.step(static_cast<int>(2.0 / w.dt()));
  EXPECT_EQ(w.strike(0, 1), kStrikeDestroyed);
  EXPECT_DOUBLE_EQ(w.vehicle(1).survival, 0.25);
  EXPECT_FALSE(w.vehicle(1).alive);
  EXPECT_EQ(w.strike(0, 1), kStrikeInvalidTarget);
  EXPECT_EQ(w.strike(1, 0), kStrikeShooterDisabled);
  EXPECT_EQ(w.strike(0, 0), kStrikeInvalidTarget);
  int strikes = 0, hits = 0, destroyed = 0;
  for (const Event& e : w.events()) {
    strikes += e.type == kStrike;
    hits += e.type == kHit;
    destroyed += e.type == kDestroyed;
  }
  EXPECT_EQ(strikes, 2);
  EXPECT_EQ(hits, 2);
  EXPECT_EQ(destroyed, 1);
}

TEST(World, StrikeHitProbabilityAndCapacity) {
  auto sc = makeScenario("      - {start: [0, 0, 0], capacity: 1}\n", "      - {start: [10, 0, 0]}\n",
                         "engagement: {hit_probability: 0.3, damage: 0.1, reload_time: 0}\n");
  int hits = 0;
  for (std::uint64_t seed = 0; seed < 400; ++seed) {
    World w(sc, seed);
    const int r = w.strike(0, 1);
    hits += r == kStrikeHit;
    EXPECT_EQ(w.strike(0, 1), kStrikeNoCapacity);
  }
  EXPECT_NEAR(hits / 400.0, 0.3, 0.07);
  // Friendly fire is refused.
  auto sc2 = makeScenario("      - {start: [0, 0, 0]}\n      - {start: [10, 0, 0]}\n");
  World w2(sc2, 1);
  EXPECT_EQ(w2.strike(0, 1), kStrikeInvalidTarget);
}

TEST(World, CollisionWithObstacleProducesEvent) {
  auto sc = makeScenario("      - {start: [0, 0, 0], speed: 1.5}\n", "",
                         "obstacles: [{x: 40, y: 0, radius: 10}]\ncontrol: {command_timeout: 0}\n");
  World w(sc, 2);
  w.setCommand(0, 1.5, 0.0, 0.0);
  w.step(static_cast<int>(60.0 / w.dt()));
  int collisions = 0;
  for (const Event& e : w.events())
    if (e.type == kCollision) {
      ++collisions;
      EXPECT_EQ(e.vehicle, 0);
      EXPECT_EQ(e.other_obstacle, 0);
      EXPECT_EQ(e.other_vehicle, -1);
    }
  EXPECT_EQ(collisions, 1);  // one contact, however long it pushes against the obstacle
  EXPECT_EQ(w.vehicle(0).collisions, 1);
  // The hull never penetrates the obstacle.
  EXPECT_GE(std::hypot(w.vehicle(0).dyn.x - 40.0, w.vehicle(0).dyn.y), 11.0 - 1e-9);
}

TEST(World, CollisionBetweenVehicles) {
  auto sc = makeScenario("      - {start: [0, 0, 0], speed: 1.0}\n",
                         "      - {start: [30, 0, 3.14159265], speed: 1.0}\n", "control: {command_timeout: 0}\n");
  World w(sc, 2);
  w.step(static_cast<int>(30.0 / w.dt()));
  int collisions = 0;
  for (const Event& e : w.events())
    if (e.type == kCollision) {
      ++collisions;
      EXPECT_EQ(e.vehicle, 0);
      EXPECT_EQ(e.other_vehicle, 1);
    }
  EXPECT_EQ(collisions, 1);
  EXPECT_GE(std::hypot(w.vehicle(0).dyn.x - w.vehicle(1).dyn.x, w.vehicle(0).dyn.y - w.vehicle(1).dyn.y), 2.0 - 1e-6);
}

TEST(World, ContactsFoundAfterTravelBeyondTheNeighbourMargin) {
  // Vehicles that start hundreds of metres apart (far outside the margin of
  // the neighbour lists, which are rebuilt as they travel) still meet: a
  // head-on pair collides once, a third vehicle hits an obstacle once, and
  // each sees the other vehicles and the obstacle by sonar.
  auto sc = makeScenario(
      "      - {start: [-200, 0, 0], speed: 2.0}\n"
      "      - {start: [0, 300, -1.5707963], speed: 2.0}\n",
      "      - {start: [200, 0, 3.14159265], speed: 2.0}\n",
      "obstacles: [{x: 0, y: -150, radius: 10}]\ncontrol: {command_timeout: 0}\n"
      "sensors: {sonar_range: 60, detection_prob_per_s: 1.0, update_period: 0.1}\n");
  World w(sc, 1);
  for (int i = 0; i < 3; ++i) w.setCommand(i, 2.0, w.vehicle(i).dyn.yaw, 0.0);
  w.step(static_cast<int>(240.0 / w.dt()));
  std::vector<std::pair<int, int>> vehicle_hits, obstacle_hits, seen;
  for (const Event& e : w.events()) {
    if (e.type == kCollision && e.other_vehicle >= 0) vehicle_hits.emplace_back(e.vehicle, e.other_vehicle);
    if (e.type == kCollision && e.other_obstacle >= 0) obstacle_hits.emplace_back(e.vehicle, e.other_obstacle);
    if (e.type == kDetection) seen.emplace_back(e.vehicle, e.other_vehicle);
  }
  EXPECT_EQ(vehicle_hits, (std::vector<std::pair<int, int>>{{0, 2}}));
  EXPECT_EQ(obstacle_hits, (std::vector<std::pair<int, int>>{{1, 0}}));
  for (int i : {0, 2}) EXPECT_NE(std::find(seen.begin(), seen.end(), std::make_pair(i, 2 - i)), seen.end()) << i;
  EXPECT_NE(std::find(seen.begin(), seen.end(), std::make_pair(1, -1)), seen.end());  // the obstacle
}

TEST(World, OutOfBoundsProducesEvent) {
  auto sc = std::make_shared<const Scenario>(
      parseScenario("name: oob\ntime_budget: 100\narea: {x_min: 0, x_max: 100, y_min: 0, y_max: 100}\n"
                    "control: {command_timeout: 0}\n"
                    "teams:\n  red:\n    vehicles:\n      - {start: [80, 50, 0], speed: 2.0}\n",
                    "oob.yaml"));
  World w(sc, 1);
  w.step(static_cast<int>(20.0 / w.dt()));
  ASSERT_EQ(w.vehicle(0).out_of_bounds, 1);
  EXPECT_TRUE(w.vehicle(0).outside);
  int n = 0;
  for (const Event& e : w.events())
    if (e.type == kOutOfBounds) {
      ++n;
      EXPECT_GT(e.x, 100.0);
      EXPECT_LT(e.x, 100.1);
    }
  EXPECT_EQ(n, 1);
}

TEST(World, CoverageOfStraightPass) {
  // One vehicle at 2 m/s for 100 s covers a 200 m x 100 m strip: 200 cells
  // of 10 m, no overlap. A second vehicle on the same track later overlaps.
  auto sc = makeScenario("      - {start: [0.5, 0.5, 0], speed: 2.0}\n", "",
                         "control: {command_timeout: 0}\ncoverage: {cell_size: 10}\n");
  World w(sc, 1);
  w.step(static_cast<int>(100.0 / w.dt()));
  const CoverageGrid& g = w.coverage(0);
  const double length = w.vehicle(0).dyn.x - 0.5;
  const double expect = length * 100.0 / 100.0;  // cells of 100 m^2
  EXPECT_NEAR(static_cast<double>(g.coveredCells()), expect, 0.05 * expect);
  EXPECT_EQ(g.overlapCells(), 0u);
  EXPECT_EQ(g.totalVisits(), g.coveredCells());

  auto sc2 = makeScenario("      - {start: [0.5, 0.5, 0], speed: 2.0}\n      - {start: [-200.5, 0.5, 0], speed: 2.0}\n",
                          "", "control: {command_timeout: 0}\ncoverage: {cell_size: 10}\n");
  World w2(sc2, 1);
  w2.step(static_cast<int>(200.0 / w2.dt()));
  const CoverageGrid& g2 = w2.coverage(0);
  EXPECT_GT(g2.overlapFraction(), 0.3);
  EXPECT_LT(g2.overlapFraction(), 0.7);
}

TEST(World, CoverageTurnDoesNotDoubleCount) {
  // A vehicle circling tightly re-sweeps the inside of its turn every update;
  // within revisit_time that adds no visits.
  auto sc = makeScenario("      - {start: [0, 0, 0], speed: 1.5}\n", "",
                         "control: {command_timeout: 0}\ncoverage: {revisit_time: 1000}\n");
  World w(sc, 1);
  w.setCommand(0, 1.5, 3.0, 0.0);
  w.step(static_cast<int>(30.0 / w.dt()));
  EXPECT_EQ(w.coverage(0).overlapCells(), 0u);
  EXPECT_GT(w.coverage(0).coveredCells(), 50u);
}

TEST(World, RandomizedStartsAvoidObstacles) {
  // Obstacle and start jitter never put a vehicle inside an obstacle.
  auto sc = makeScenario("      - {start: [0, 0, 0]}\n      - {start: [30, 0, 0]}\n", "",
                         "obstacles: [{x: 15, y: 0, radius: 10}]\n"
                         "randomize: {position_sigma: 8, yaw_sigma: 0.2, obstacle_sigma: 8}\n");
  std::vector<double> xs;
  for (std::uint64_t seed = 0; seed < 200; ++seed) {
    World w(sc, seed);
    for (int i = 0; i < 2; ++i) {
      const auto& v = w.vehicle(i).dyn;
      const auto& o = w.obstacles()[0];
      EXPECT_GE(std::hypot(v.x - o.x, v.y - o.y), o.radius + 1.0) << seed;
    }
    xs.push_back(w.vehicle(0).dyn.x);
  }
  std::sort(xs.begin(), xs.end());
  EXPECT_LT(xs.front(), -5.0);  // the jitter is real
  EXPECT_GT(xs.back(), 5.0);
}

TEST(World, EnergyDecreases) {
  auto sc = makeScenario("      - {start: [0, 0, 0], speed: 1.5}\n", "", "control: {command_timeout: 0}\n");
  World w(sc, 1);
  w.step(static_cast<int>(100.0 / w.dt()));
  // About 15 W hotel + 3.86 N * 1.54 m/s / 0.5 = 27 W for 100 s out of 3.6 MJ.
  EXPECT_NEAR(1.0 - w.vehicle(0).energy, 100.0 * 26.9 / 3.6e6, 1e-4);
}

namespace {

std::vector<double> snapshot(const World& w) {
  std::vector<double> out;
  for (const auto& v : w.vehicles()) {
    const double f[] = {v.dyn.x, v.dyn.y,      v.dyn.yaw,    v.dyn.u,    v.dyn.v,
                        v.dyn.r, v.dyn.thrust, v.dyn.rudder, v.survival, v.energy};
    out.insert(out.end(), std::begin(f), std::end(f));
  }
  for (const auto& e : w.events()) {
    out.push_back(e.time);
    out.push_back(e.type);
    out.push_back(e.vehicle);
  }
  for (int t = 0; t < w.teamCount(); ++t)
    for (auto c : w.coverage(t).counts()) out.push_back(c);
  return out;
}

void drive(World& w) {
  for (int k = 0; k < 60; ++k) {
    for (int i = 0; i < w.vehicleCount(); ++i) w.setCommand(i, 1.0 + 0.1 * i, 0.3 * k + i, 0.0);
    w.step(50);
  }
}

// FNV-1a digest of a driven batch: every vehicle's state and contacts, the
// events and the coverage grids after each stretch of steps.
struct Digest {
  std::uint64_t h = 1469598103934665603ULL;
  void add(const void* p, std::size_t n) {
    const unsigned char* c = static_cast<const unsigned char*>(p);
    for (std::size_t i = 0; i < n; ++i) {
      h ^= c[i];
      h *= 1099511628211ULL;
    }
  }
  template <class T>
  void v(T x) {
    add(&x, sizeof x);
  }
  void world(const World& w) {
    for (int i = 0; i < w.vehicleCount(); ++i) {
      const VehicleState s = w.vehicle(i);
      for (double d : {s.dyn.u, s.dyn.v, s.dyn.r, s.dyn.x, s.dyn.y, s.dyn.yaw, s.dyn.thrust, s.dyn.rudder, s.dyn.depth,
                       s.survival, s.energy, s.speed_cmd, s.heading_cmd, s.depth_cmd, s.cmd_time, s.thrust_cmd,
                       s.rudder_cmd, s.last_strike_time})
        v(d);
      for (int k : {int(s.alive), s.capacity, int(s.cmd_stale), s.collisions, s.out_of_bounds, int(s.outside),
                    s.touching_obstacle, s.touching_vehicle, s.strikes_made})
        v(k);
      Contact c[64];
      const int n = w.contacts(i, c, 64);
      v(n);
      for (int k = 0; k < n; ++k) {
        v(c[k].vehicle);
        v(c[k].obstacle);
        v(c[k].kind);
        v(c[k].range);
        v(c[k].bearing);
        v(c[k].held_time);
      }
    }
    for (const Event& e : w.events()) {
      v(e.time);
      v(e.type);
      v(e.vehicle);
      v(e.other_vehicle);
      v(e.other_obstacle);
      v(e.x);
      v(e.y);
      v(e.value);
    }
    for (int t = 0; t < w.teamCount(); ++t) {
      const auto c = w.coverage(t).counts();
      add(c.data(), c.size() * sizeof(c[0]));
    }
  }
};

// Drives 6 worlds of a scenario for 60 stretches of 10-49 steps: half the
// vehicles head for the centre of the area (so they meet, collide and see
// each other), the rest on random headings and depths, some left without
// commands (the hold limit), strikes at random, a lost vehicle and a reset.
std::uint64_t drivenDigest(std::shared_ptr<const Scenario> sc, double dt) {
  const int S = 6, V = static_cast<int>(sc->vehicles.size());
  std::vector<std::uint64_t> seeds;
  for (int s = 0; s < S; ++s) seeds.push_back(1000 + 7 * s);
  WorldOptions opt;
  opt.dt = dt;
  Batch b(sc, seeds, opt);
  Digest h;
  Rng drive(5);
  const double cx = 0.5 * (sc->area.x_min + sc->area.x_max), cy = 0.5 * (sc->area.y_min + sc->area.y_max);
  std::vector<double> sp(S * V), hd(S * V), dp(S * V);
  for (int round = 0; round < 60; ++round) {
    for (int s = 0; s < S; ++s)
      for (int v = 0; v < V; ++v) {
        const VehicleState st = b.world(s).vehicle(v);
        const double u = drive.uniform();
        const int k = s * V + v;
        sp[k] = (v % 5 == 4 && round > 20) ? NAN : 0.3 + 2.5 * drive.uniform();
        hd[k] = u < 0.5 ? std::atan2(cy - st.dyn.y, cx - st.dyn.x) : (u < 0.6 ? NAN : 7.0 * drive.uniform() - 3.5);
        dp[k] = u < 0.2 ? 10.0 * drive.uniform() : NAN;
      }
    b.setCommands(sp.data(), hd.data(), dp.data());
    if (round % 3 == 1)
      for (int s = 0; s < S; ++s)
        for (int v = 0; v < V; ++v) {
          const int target = static_cast<int>(drive.uniform() * V);
          if (drive.uniform() < 0.3) h.v(b.world(s).strike(v, target));
        }
    if (round == 30) b.world(1).lose(0);
    b.step(10 + static_cast<int>(drive.uniform() * 40));
    for (int s = 0; s < S; ++s) {
      h.world(b.world(s));
      b.world(s).clearEvents();
    }
    if (round == 40) {
      for (auto& s : seeds) s += 77;
      b.reset(seeds);
    }
  }
  return h.h;
}

}  // namespace

TEST(Determinism, DrivenWorldsMatchTheRecordedDigests) {
  // Digests of drivenDigest recorded with the world of commit e03dfe5 (per
  // world controllers objects, every vehicle pair swept and every obstacle
  // looked up in a grid each step, sonar windows re-sorted every update):
  // the lane controllers and the neighbour lists change nothing, bit for
  // bit, in states, contacts, events or coverage. A deliberate change of the
  // world's arithmetic or rules records them anew.
  struct Case {
    const char* scenario;
    double dt;
    std::uint64_t digest;
  };
  const Case cases[] = {
      {"default", 0, 0xced2b16e4ca45eebULL},
      {"default", 0.05, 0x03d166a12bb03b0eULL},
      {"coop_search", 0, 0x81a99e0ea87f99a2ULL},
      {"coop_search", 0.05, 0xb7849dd8379bfebeULL},
      {"coop_search_random", 0, 0x6dd7099bb60d59bbULL},
      {"coop_search_random", 0.05, 0xb05df919578cf454ULL},
      {"test_six", 0, 0x7c6295d869a322acULL},
      {"test_six", 0.05, 0x22c09f0100034c66ULL},
  };
  for (const Case& c : cases) {
    auto sc =
        std::make_shared<const Scenario>(loadScenario(std::string(AUV_SCENARIO_DIR) + "/" + c.scenario + ".yaml"));
    EXPECT_EQ(drivenDigest(sc, c.dt), c.digest) << c.scenario << " dt " << c.dt;
  }
}

TEST(Determinism, SameSeedSameTrajectoryBitForBit) {
  auto sc = std::make_shared<const Scenario>(loadScenario(std::string(AUV_SCENARIO_DIR) + "/default.yaml"));
  World a(sc, 42), b(sc, 42), c(sc, 43);
  drive(a);
  drive(b);
  drive(c);
  const auto sa = snapshot(a), sb = snapshot(b), scc = snapshot(c);
  ASSERT_EQ(sa.size(), sb.size());
  EXPECT_EQ(0, std::memcmp(sa.data(), sb.data(), sa.size() * sizeof(double)));
  EXPECT_NE(sa, scc);
  // reset(seed) reproduces a fresh world.
  a.reset(42);
  drive(a);
  const auto sr = snapshot(a);
  ASSERT_EQ(sr.size(), sb.size());
  EXPECT_EQ(0, std::memcmp(sr.data(), sb.data(), sr.size() * sizeof(double)));
}

TEST(Determinism, BatchIndependentOfThreadCount) {
  auto sc = std::make_shared<const Scenario>(loadScenario(std::string(AUV_SCENARIO_DIR) + "/default.yaml"));
  std::vector<std::uint64_t> seeds;
  for (int s = 0; s < 8; ++s) seeds.push_back(100 + s);
  Batch one(sc, seeds), three(sc, seeds), four(sc, seeds);
  std::vector<double> sp(8 * one.vehicles(), 1.2), hd(8 * one.vehicles(), 0.5), dp(8 * one.vehicles(), 0.0);
  for (int k = 0; k < 10; ++k) {
    one.setCommands(sp.data(), hd.data(), dp.data());
    three.setCommands(sp.data(), hd.data(), dp.data());
    four.setCommands(sp.data(), hd.data(), dp.data());
    one.step(50, 1);
    three.step(50, 3);  // blocks of 3, 3 and 2 worlds: lane ranges off the pack boundaries
    four.step(50, 4);
  }
  for (int s = 0; s < 8; ++s) {
    const auto a = snapshot(one.world(s)), b = snapshot(four.world(s)), c = snapshot(three.world(s));
    ASSERT_EQ(a.size(), b.size());
    ASSERT_EQ(a.size(), c.size());
    EXPECT_EQ(0, std::memcmp(a.data(), b.data(), a.size() * sizeof(double))) << s;
    EXPECT_EQ(0, std::memcmp(a.data(), c.data(), a.size() * sizeof(double))) << s;
  }
  // Different seeds give different worlds.
  EXPECT_NE(snapshot(one.world(0)), snapshot(one.world(1)));
}

TEST(Determinism, BatchWorldsMatchWorldsOnTheirOwn) {
  // The batch's shared lanes (every vehicle of every world in one array)
  // give each world exactly what a World with lanes of its own gives; here
  // with 6 vehicles per world, so worlds straddle the 4-lane packs.
  auto sc = std::make_shared<const Scenario>(loadScenario(std::string(AUV_SCENARIO_DIR) + "/test_six.yaml"));
  std::vector<std::uint64_t> seeds{5, 6, 7};
  Batch batch(sc, seeds);
  const int nv = batch.vehicles();
  for (int k = 0; k < 60; ++k) {
    std::vector<double> sp(3 * nv), hd(3 * nv), dp(3 * nv, 0.0);
    for (int i = 0; i < 3 * nv; ++i) {
      sp[i] = 1.0 + 0.1 * (i % nv);
      hd[i] = 0.3 * k + i % nv;
    }
    batch.setCommands(sp.data(), hd.data(), dp.data());
    batch.step(50);
  }
  for (int s = 0; s < 3; ++s) {
    World alone(sc, seeds[s]);
    drive(alone);
    const auto a = snapshot(alone), b = snapshot(batch.world(s));
    ASSERT_EQ(a.size(), b.size());
    EXPECT_EQ(0, std::memcmp(a.data(), b.data(), a.size() * sizeof(double))) << s;
  }
}

TEST(Determinism, BatchWorldResetOnItsOwnMatchesAFreshWorld) {
  // A world of a batch reset on its own runs its controllers on other steps
  // than its neighbours; each still matches a World driven alike.
  auto sc = std::make_shared<const Scenario>(loadScenario(std::string(AUV_SCENARIO_DIR) + "/test_six.yaml"));
  std::vector<std::uint64_t> seeds{5, 6, 7};
  Batch batch(sc, seeds);
  World first(sc, 5), second(sc, 6);
  const int nv = batch.vehicles();
  std::vector<double> sp(3 * nv, 1.3), hd(3 * nv), dp(3 * nv, 0.0);
  auto command = [&](int k) {
    for (int i = 0; i < 3 * nv; ++i) hd[i] = 0.2 * k + i % nv;
    batch.setCommands(sp.data(), hd.data(), dp.data());
    for (int v = 0; v < nv; ++v) {
      first.setCommand(v, 1.3, hd[v], 0.0);
      second.setCommand(v, 1.3, hd[v], 0.0);
    }
  };
  command(0);
  batch.step(37);
  first.step(37);
  batch.world(1).reset(6);
  second.reset(6);
  for (int k = 1; k < 20; ++k) {
    command(k);
    batch.step(23);
    first.step(23);
    second.step(23);
  }
  const auto a = snapshot(first), b = snapshot(batch.world(0)), c = snapshot(second), d = snapshot(batch.world(1));
  ASSERT_EQ(a.size(), b.size());
  ASSERT_EQ(c.size(), d.size());
  EXPECT_EQ(0, std::memcmp(a.data(), b.data(), a.size() * sizeof(double)));
  EXPECT_EQ(0, std::memcmp(c.data(), d.data(), c.size() * sizeof(double)));
}

TEST(World, VehiclePairsFoundWhateverTheirOrderInX) {
  // Overlapping pairs far apart in index, with equal x, and in reverse x
  // order are all separated and reported once; vehicles close in x but far
  // in y are not.
  auto sc = makeScenario(
      "      - {start: [100, 0, 0]}\n"  // 0 overlaps 4
      "      - {start: [0, 50, 0]}\n"   // 1 overlaps 2 (same x)
      "      - {start: [0, 51, 0]}\n"
      "      - {start: [0.5, 300, 0]}\n",  // 3: same x as 1 and 2, far in y
      "      - {start: [99, 0.5, 0]}\n",   // 4
      "control: {command_timeout: 0}\n");
  World w(sc, 1);
  w.step();
  std::vector<std::pair<int, int>> pairs;
  for (const Event& e : w.events())
    if (e.type == kCollision) pairs.emplace_back(e.vehicle, e.other_vehicle);
  std::sort(pairs.begin(), pairs.end());
  const std::vector<std::pair<int, int>> expected{{0, 4}, {1, 2}};
  EXPECT_EQ(pairs, expected);
  EXPECT_EQ(w.vehicle(3).collisions, 0);
  for (auto p : expected)
    EXPECT_GE(std::hypot(w.vehicle(p.first).dyn.x - w.vehicle(p.second).dyn.x,
                         w.vehicle(p.first).dyn.y - w.vehicle(p.second).dyn.y),
              2.0 - 1e-9);
  // Still touching next step: no new event.
  w.clearEvents();
  w.step();
  for (const Event& e : w.events()) EXPECT_NE(e.type, kCollision);
}

TEST(World, SonarWindowFindsExactlyTheVehiclesInRange) {
  // 40 vehicles scattered over 1 km, certain detection: after each sonar
  // update every observer holds exactly the vehicles within sonar range
  // (checked against all pairs).
  std::ostringstream red, blue;
  Rng rng(3);
  for (int i = 0; i < 40; ++i)
    (i % 2 ? blue : red) << "      - {start: [" << 1000.0 * rng.uniform() << ", " << 1000.0 * rng.uniform() << ", "
                         << 6.0 * rng.uniform() << "], speed: 1.5}\n";
  auto sc = makeScenario(red.str(), blue.str(),
                         "sensors: {sonar_range: 150, detection_prob_per_s: 1.0, update_period: 0.1}\n"
                         "control: {command_timeout: 0}\n");
  World w(sc, 1);
  std::vector<Contact> buf(64);
  int checked = 0;
  for (int u = 0; u < 100; ++u) {
    w.step(5);  // one sonar update
    for (int i = 0; i < w.vehicleCount(); ++i) {
      const int n = w.contacts(i, buf.data(), 64);
      std::vector<int> held, truth;
      for (int c = 0; c < n; ++c) held.push_back(buf[c].vehicle);
      const VehicleState a = w.vehicle(i);
      for (int j = 0; j < w.vehicleCount(); ++j) {
        const VehicleState b = w.vehicle(j);
        if (j != i && std::hypot(a.dyn.x - b.dyn.x, a.dyn.y - b.dyn.y) <= 150.0) truth.push_back(j);
      }
      std::sort(held.begin(), held.end());
      ASSERT_EQ(held, truth) << "observer " << i << " update " << u;
      checked += static_cast<int>(truth.size());
    }
  }
  EXPECT_GT(checked, 1000);  // the vehicles did meet
}

TEST(ClosedLoop, RolloutStepWithinOnePercentOfFiftyHertz) {
  // The documented bound for rollouts: over a 600 s manoeuvre whose speed
  // and heading set-points change every 30 s, dt = 0.05 s stays within 1 %
  // of the path length of the dt = 0.02 s trajectory (sampled every 0.4 s).
  auto track = [](double dt) {
    auto sc = makeScenario("      - {start: [0, 0, 0], speed: 1.5}\n", "", "control: {command_timeout: 0}\n");
    WorldOptions opt;
    opt.dt = dt;
    opt.sensors = opt.coverage = false;
    World w(sc, 1, opt);
    Rng plan(5);
    std::vector<std::pair<double, double>> legs;
    for (int k = 0; k < 20; ++k) legs.emplace_back(0.8 + 1.6 * plan.uniform(), kPi * (2.0 * plan.uniform() - 1.0));
    std::vector<std::pair<double, double>> xy;
    const int per = static_cast<int>(std::lround(0.4 / dt));
    for (int k = 0; k < 1500; ++k) {
      const auto& leg = legs[static_cast<int>(k * 0.4 / 30.0)];
      w.setCommand(0, leg.first, leg.second, 0.0);
      w.step(per);
      xy.emplace_back(w.vehicle(0).dyn.x, w.vehicle(0).dyn.y);
    }
    return xy;
  };
  const auto ref = track(0.02), coarse = track(0.05);
  double path = 0.0, worst = 0.0;
  for (std::size_t k = 0; k < ref.size(); ++k) {
    if (k > 0) path += std::hypot(ref[k].first - ref[k - 1].first, ref[k].second - ref[k - 1].second);
    worst = std::max(worst, std::hypot(ref[k].first - coarse[k].first, ref[k].second - coarse[k].second));
  }
  EXPECT_GT(path, 800.0);
  EXPECT_LE(worst / path, 0.01) << worst << " m over " << path << " m";
}

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}
