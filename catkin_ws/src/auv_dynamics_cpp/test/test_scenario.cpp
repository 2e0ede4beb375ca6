// Scenario parsing: the shipped files load; bad files fail with one clear
// message naming the file and the field.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "auv_dynamics_cpp/scenario.hpp"
#include "auv_dynamics_cpp/world.hpp"

using namespace auv;

namespace {

const std::string kBase = "name: t\ntime_budget: 60\ndt: 0.02\narea: {x_min: 0, x_max: 100, y_min: 0, y_max: 100}\n";
const std::string kTeams = "teams:\n  red:\n    vehicles:\n      - {start: [10, 10, 0]}\n";

std::string errorOf(const std::string& text) {
  try {
    parseScenario(text, "scenarios/x.yaml");
  } catch (const ScenarioError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(Scenario, ShippedFilesLoad) {
  for (const char* f : {"default.yaml", "test_six.yaml"}) {
    const Scenario s = loadScenario(std::string(AUV_SCENARIO_DIR) + "/" + f);
    EXPECT_FALSE(s.vehicles.empty()) << f;
    EXPECT_EQ(s.teams.size(), 2u) << f;
  }
  const Scenario s = loadScenario(std::string(AUV_SCENARIO_DIR) + "/test_six.yaml");
  EXPECT_EQ(s.vehicles.size(), 6u);
  EXPECT_EQ(s.vehicles[0].name, "red_0");
  EXPECT_EQ(s.vehicles[3].name, "blue_0");
  EXPECT_EQ(s.vehicles[3].team_index, 1);
  EXPECT_EQ(s.vehicles[2].role, "striker");
  EXPECT_DOUBLE_EQ(s.vehicles[2].L, 2.0);
  EXPECT_EQ(s.obstacles.size(), 3u);
  EXPECT_EQ(s.seed, 7u);
}

TEST(Scenario, DefaultsApply) {
  const Scenario s = parseScenario(kBase + kTeams, "x.yaml");
  EXPECT_DOUBLE_EQ(s.sensors.sonar_range, 150.0);
  EXPECT_DOUBLE_EQ(s.sensors.classification_dwell, 5.0);
  EXPECT_DOUBLE_EQ(s.sensors.swath_half_width, 50.0);
  EXPECT_DOUBLE_EQ(s.sensors.comms_range, 500.0);
  EXPECT_DOUBLE_EQ(s.engagement.strike_range, 30.0);
  EXPECT_DOUBLE_EQ(s.control.speed_gains.kp, 15.0);
  EXPECT_DOUBLE_EQ(s.control.heading_gains.kd, 0.8);
  EXPECT_DOUBLE_EQ(s.control.speed_period, 0.4);
  EXPECT_DOUBLE_EQ(s.control.heading_period, 0.04);
  EXPECT_EQ(s.vehicles[0].capacity, 2);
  EXPECT_EQ(s.seed, 0u);
}

TEST(Scenario, MissionMappingIsIgnored) {
  const Scenario s = parseScenario(kBase + kTeams + "mission:\n  metric: coverage\n  weights: {a: 1}\n", "x.yaml");
  EXPECT_EQ(s.vehicles.size(), 1u);
}

TEST(Scenario, ErrorsNameFileLineAndField) {
  EXPECT_EQ(errorOf(kBase + "teams:\n  red:\n    vehicles:\n      - {start: [10, 10]}\n"),
            "scenarios/x.yaml:8: teams.red.vehicles[0].start: expected 3 numbers [x, y, yaw]");
  EXPECT_EQ(errorOf(kBase + "teams:\n  red:\n    vehicles:\n      - {start: [1, 1, 0]}\n      - {start: [1, 1, a]}\n"),
            "scenarios/x.yaml:9: teams.red.vehicles[1].start: expected 3 numbers [x, y, yaw]");
  EXPECT_NE(errorOf(kBase + kTeams + "sensors: {sonar_rnge: 3}\n")
                .find("scenarios/x.yaml:9: sensors.sonar_rnge: unknown field"),
            std::string::npos);
  EXPECT_EQ(errorOf("name: t\ntime_budget: 60\n" + kTeams), "scenarios/x.yaml:1: area: missing required field");
  EXPECT_EQ(errorOf(kBase + kTeams + "engagement: {capacity: 1.5}\n"),
            "scenarios/x.yaml:9: engagement.capacity: expected an integer, got a scalar '1.5'");
  EXPECT_EQ(errorOf(kBase + kTeams + "sensors: {detection_prob_per_s: 2}\n"),
            "scenarios/x.yaml:9: sensors.detection_prob_per_s: must be in [0, 1] (got 2)");
  EXPECT_EQ(errorOf(kBase + kTeams + "sensors: {comms_range: [1, 2]}\n"),
            "scenarios/x.yaml:9: sensors.comms_range: expected a number, got a list");
  EXPECT_EQ(errorOf(kBase + "teams:\n  Red:\n    vehicles:\n      - {start: [10, 10, 0]}\n"),
            "scenarios/x.yaml:6: teams.Red: team names must match [a-z][a-z0-9]* (they name ROS topics)");
  EXPECT_EQ(errorOf(kBase + "teams:\n  red:\n    vehicles:\n      - {start: [500, 10, 0]}\n"),
            "scenarios/x.yaml:8: teams.red.vehicles[0].start: start position is outside the area");
  EXPECT_EQ(errorOf(kBase + "obstacles: [{x: 10, y: 10, radius: 5}]\n" + kTeams),
            "scenarios/x.yaml:9: teams.red.vehicles[0].start: start position is inside obstacles[0]");
  EXPECT_EQ(errorOf(kBase + "obstacles: [{x: 10, y: 10}]\n" + kTeams),
            "scenarios/x.yaml:5: obstacles[0].radius: missing required field");
  EXPECT_EQ(
      errorOf(kBase + kTeams + "control: {heading_period: 0.05}\n"),
      "scenarios/x.yaml:9: control.heading_period: 0.05 s is not a whole multiple of the physics step dt = 0.02 s");
  EXPECT_EQ(errorOf(kBase + "teams:\n  red:\n    vehicles: []\n"),
            "scenarios/x.yaml:7: teams.red.vehicles: expected a non-empty list");
  EXPECT_EQ(errorOf(kBase + kTeams + "mission: 3\n"), "scenarios/x.yaml:9: mission: expected a mapping");
  EXPECT_EQ(errorOf(kBase + "area: {x_min: 0, x_max: 0, y_min: 0, y_max: 1}\n" + kTeams),
            "scenarios/x.yaml:5: area: duplicate field");
  EXPECT_EQ(errorOf("name: t\ntime_budget: 60\narea: {x_min: 0, x_max: 0, y_min: 0, y_max: 1}\n" + kTeams),
            "scenarios/x.yaml:3: area.x_max: must be greater than area.x_min");
  EXPECT_EQ(errorOf(kBase + kTeams + "randomize: {uniform_start_team: green}\n"),
            "scenarios/x.yaml:9: randomize.uniform_start_team: no team 'green' in teams");
  EXPECT_EQ(errorOf(""), "scenarios/x.yaml:1: the file is empty");
  const std::string syntax = errorOf("name: [unclosed\n");
  EXPECT_EQ(syntax.rfind("scenarios/x.yaml:", 0), 0u) << syntax;
  EXPECT_NE(syntax.find("YAML syntax error"), std::string::npos);
}

TEST(Scenario, ErrorCarriesItsPartsAndALineForChecksMadeAfterReading) {
  try {
    parseScenario(kBase + kTeams + "vehicle: {actuator_tau: 0.005}\n", "x.yaml");
    FAIL() << "no error";
  } catch (const ScenarioError& e) {
    EXPECT_EQ(e.file(), "x.yaml");
    EXPECT_EQ(e.line(), 9);
    EXPECT_EQ(e.path(), "vehicle.actuator_tau");
    EXPECT_EQ(e.reason(),
              "0.005 s is shorter than half the physics step dt = 0.02 s (the actuator lag would be "
              "unstable)");
  }
  // A default value has no line of its own: the check names the enclosing field's line.
  try {
    parseScenario("name: t\ntime_budget: 60\ndt: 0.025\narea: {x_min: 0, x_max: 100, y_min: 0, y_max: 100}\n" + kTeams,
                  "x.yaml");
    FAIL() << "no error";
  } catch (const ScenarioError& e) {
    EXPECT_EQ(e.path(), "control.heading_period");
    EXPECT_EQ(e.line(), 0);
  }
}

TEST(Scenario, MissingFile) {
  try {
    loadScenario("/nonexistent/s.yaml");
    FAIL() << "no error";
  } catch (const ScenarioError& e) {
    EXPECT_STREQ(e.what(), "/nonexistent/s.yaml: cannot open the file");
  }
}

TEST(Scenario, WorldChecksPeriodsAgainstItsStep) {
  auto s = std::make_shared<const Scenario>(parseScenario(kBase + kTeams, "x.yaml"));
  WorldOptions o;
  o.dt = 0.03;  // 0.04 s heading period is not a multiple of 0.03 s
  EXPECT_THROW(World(s, 1, o), ScenarioError);
  o.dt = 0.05;  // periods below dt run every step
  World w(s, 1, o);
  EXPECT_DOUBLE_EQ(w.headingPeriod(), 0.05);
  EXPECT_DOUBLE_EQ(w.speedPeriod(), 0.4);
}

// The files of the simulator-crash reports: each validated, then divided by zero (a period / dt
// overflowing int to 0, then a modulo by 0) or put NaN into the state. Each now fails in the
// reader, naming the field.
TEST(Scenario, NumbersOutsideTheirRangeNameTheField) {
  const std::string base_no_dt = "name: t\ntime_budget: 60\narea: {x_min: 0, x_max: 100, y_min: 0, y_max: 100}\n";
  const struct {
    std::string text, field;
  } cases[] = {
      {kBase + kTeams + "sensors: {update_period: 2147483648}\n", "sensors.update_period: must be in (0, 3600]"},
      {kBase + kTeams + "coverage: {update_period: 1e308}\n", "coverage.update_period: must be in (0, 3600]"},
      {base_no_dt + "dt: 1e-320\n" + kTeams, "dt: must be in [0.0001, 1]"},
      {kBase + kTeams + "randomize: {yaw_sigma: 1e308}\n", "randomize.yaw_sigma: must be in [0, 6.28319]"},
      {kBase + kTeams + "randomize: {position_sigma: 1e300}\n", "randomize.position_sigma: must be in [0, 1e+06]"},
      {kBase + kTeams + "sensors: {max_contacts: 4294967297}\n", "sensors.max_contacts: must be in [1, 1024]"},
      {kBase + kTeams + "engagement: {capacity: 9223372036854775807}\n",
       "engagement.capacity: must be in [0, 1000000]"},
      {kBase + kTeams + "engagement: {capacity: 99999999999999999999}\n", "engagement.capacity: expected an integer"},
      {kBase + kTeams + "vehicle: {actuator_tau: 1e-9}\n", "vehicle.actuator_tau: must be in [0.0001, 10000]"},
      {kBase + kTeams + "vehicle: {energy_capacity: 1e-300}\n", "vehicle.energy_capacity: must be in [1, 1e+15]"},
      {kBase + kTeams + "vehicle: {max_depth: -1}\n", "vehicle.max_depth: must be in (0, 12000]"},
      {kBase + kTeams + "control: {speed_gains: {kp: 1e300}}\n", "control.speed_gains.kp: must be in [0, 1e+06]"},
      {kBase + kTeams + "control: {command_timeout: -1e300}\n", "control.command_timeout: must be in [-1e+06, 1e+06]"},
      {kBase + kTeams + "coverage: {cell_size: 1e-300}\n", "coverage.cell_size: gives more than 4 million cells"},
      {"name: t\ntime_budget: 1e300\narea: {x_min: 0, x_max: 100, y_min: 0, y_max: 100}\n" + kTeams,
       "time_budget: must be in (0, 1e+06]"},
      {"name: t\ntime_budget: 60\narea: {x_min: -1e308, x_max: 1e308, y_min: 0, y_max: 100}\n" + kTeams,
       "area.x_min: must be in [-1e+07, 1e+07]"},
      {kBase + "teams:\n  red:\n    vehicles:\n      - {start: [10, 10, 1e300]}\n",
       "teams.red.vehicles[0].start: yaw must be in [-100, 100] rad"},
      {kBase + "teams:\n  red:\n    vehicles:\n      - {start: [10, 10, 0], depth: 200}\n",
       "teams.red.vehicles[0].depth: must be in [0, 100]"},
      {kBase + "teams:\n  red:\n    vehicles:\n      - {start: [10, 10, 0], L: .inf}\n",
       "teams.red.vehicles[0].L: expected a number"},
      {base_no_dt + "dt: 0.5\nvehicle: {actuator_tau: 0.2}\n" + kTeams,
       "vehicle.actuator_tau: 0.2 s is shorter than half the physics step dt = 0.5 s"},
      // dt x top speed beyond the stable RK4 step (NaN states at dt 0.8 s, or at 0.1 s with 1000 N).
      {base_no_dt + "dt: 0.5\n" + kTeams, "dt: the physics step 0.5 s is too long for a top speed of 2.72"},
      {base_no_dt + "dt: 0.1\nvehicle: {thrust_max: 1000}\n" + kTeams,
       "dt: the physics step 0.1 s is too long for a top speed of 24.8"},
  };
  for (const auto& c : cases) {
    const std::string e = errorOf(c.text);
    const std::size_t after_line = e.find(": ");
    EXPECT_EQ(e.rfind("scenarios/x.yaml:", 0), 0u) << "got: " << e;
    EXPECT_EQ(e.compare(after_line + 2, c.field.size(), c.field), 0) << "got: " << e << "\nfor:\n" << c.text;
  }
}

TEST(Scenario, WorldRefusesAStepOutsideTheRange) {
  auto s = std::make_shared<const Scenario>(parseScenario(kBase + kTeams, "x.yaml"));
  WorldOptions o;
  o.dt = 1e-320;
  EXPECT_THROW(World(s, 1, o), ScenarioError);
  o.dt = 2.0;
  EXPECT_THROW(World(s, 1, o), ScenarioError);
  o.dt = 1.0;  // inside [1e-4, 1] s, but 2.7 m per step at top speed: the integration would diverge
  EXPECT_THROW(World(s, 1, o), ScenarioError);
  o.dt = 0.2;
  World ok(s, 1, o);
}

TEST(Scenario, StepsPerPeriodStaysInsideInt) {
  EXPECT_EQ(stepsPerPeriod(1e308, 1e-4), kMaxStepsPerPeriod);
  EXPECT_EQ(stepsPerPeriod(std::numeric_limits<double>::infinity(), 0.02), kMaxStepsPerPeriod);
  EXPECT_EQ(stepsPerPeriod(std::nan(""), 0.02), 1);
  EXPECT_EQ(stepsPerPeriod(0.2, 0.02), 10);
}

TEST(Scenario, CommandsAreClampedAndNaNNeverEntersTheState) {
  auto s = std::make_shared<const Scenario>(parseScenario(kBase + kTeams + "vehicle: {max_depth: 40}\n", "x.yaml"));
  World w(s, 1, WorldOptions());
  const double inf = std::numeric_limits<double>::infinity();
  w.setCommand(0, 1.0, 0.5, 1e12);
  EXPECT_DOUBLE_EQ(w.vehicle(0).depth_cmd, 40.0);  // the depth limit, not 1e12 m
  w.setCommand(0, std::nan(""), inf, std::nan(""));
  EXPECT_DOUBLE_EQ(w.vehicle(0).speed_cmd, 1.0);
  EXPECT_DOUBLE_EQ(w.vehicle(0).heading_cmd, 0.5);
  EXPECT_DOUBLE_EQ(w.vehicle(0).depth_cmd, 40.0);
  w.setCommand(0, inf, -inf, -inf);
  EXPECT_DOUBLE_EQ(w.vehicle(0).speed_cmd, s->vehicles[0].max_speed);
  EXPECT_DOUBLE_EQ(w.vehicle(0).heading_cmd, 0.5);
  EXPECT_DOUBLE_EQ(w.vehicle(0).depth_cmd, 0.0);
  w.setCommand(0, 2.0, 1.0, 1e12);
  w.step(5000);  // 100 s: the vehicle levels off at the limit
  const auto& v = w.vehicle(0);
  for (double x : {v.dyn.x, v.dyn.y, v.dyn.yaw, v.dyn.u, v.dyn.v, v.dyn.r, v.dyn.depth, v.energy})
    EXPECT_TRUE(std::isfinite(x));
  EXPECT_LE(v.dyn.depth, 40.0 + 1e-9);
  EXPECT_NEAR(v.dyn.depth, 40.0, 1e-6);
}

TEST(Scenario, DeepNestingAndHugeFilesAreRejectedWithTheLine) {
  const std::string deep = kBase + "teams: " + std::string(500, '[') + "\n";
  EXPECT_NE(errorOf(deep).find("nesting deeper than 64 levels"), std::string::npos) << errorOf(deep);
  const std::string closed = kBase + "teams: " + std::string(100, '[') + std::string(100, ']') + "\n";
  EXPECT_EQ(errorOf(closed).rfind("scenarios/x.yaml:5: nesting deeper than 64 levels", 0), 0u) << errorOf(closed);
  const std::string shallow = kBase + kTeams + "mission: {a: {b: {c: [[[1]]]}}}\n";
  EXPECT_EQ(errorOf(shallow), "");
  const std::string huge = kBase + kTeams + "description: \"" + std::string(17u << 20, 'x') + "\"\n";
  EXPECT_EQ(errorOf(huge), "scenarios/x.yaml: the file is larger than 16 MiB");
}

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}
