// Scenario parsing: the shipped files load; bad files fail with one clear
// message naming the file and the field.
#include <gtest/gtest.h>

#include <string>

#include "auv_dynamics_cpp/scenario.hpp"
#include "auv_dynamics_cpp/world.hpp"

using namespace auv;

namespace {

const std::string kBase =
    "name: t\ntime_budget: 60\ndt: 0.02\narea: {x_min: 0, x_max: 100, y_min: 0, y_max: 100}\n";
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

TEST(Scenario, ErrorsNameFileAndField) {
  EXPECT_EQ(errorOf(kBase + "teams:\n  red:\n    vehicles:\n      - {start: [10, 10]}\n"),
            "scenarios/x.yaml: teams.red.vehicles[0].start: expected 3 numbers [x, y, yaw]");
  EXPECT_EQ(errorOf(kBase + "teams:\n  red:\n    vehicles:\n      - {start: [1, 1, 0]}\n      - {start: [1, 1, a]}\n"),
            "scenarios/x.yaml: teams.red.vehicles[1].start: expected 3 numbers [x, y, yaw]");
  EXPECT_NE(errorOf(kBase + kTeams + "sensors: {sonar_rnge: 3}\n")
                .find("scenarios/x.yaml: sensors.sonar_rnge: unknown field"),
            std::string::npos);
  EXPECT_EQ(errorOf("name: t\ntime_budget: 60\n" + kTeams), "scenarios/x.yaml: area: missing required field");
  EXPECT_EQ(errorOf(kBase + kTeams + "engagement: {capacity: 1.5}\n"),
            "scenarios/x.yaml: engagement.capacity: expected an integer, got a scalar '1.5'");
  EXPECT_EQ(errorOf(kBase + kTeams + "sensors: {detection_prob_per_s: 2}\n"),
            "scenarios/x.yaml: sensors.detection_prob_per_s: must be in [0, 1] (got 2.000000)");
  EXPECT_EQ(errorOf(kBase + kTeams + "sensors: {comms_range: [1, 2]}\n"),
            "scenarios/x.yaml: sensors.comms_range: expected a number, got a list");
  EXPECT_EQ(errorOf(kBase + "teams:\n  Red:\n    vehicles:\n      - {start: [10, 10, 0]}\n"),
            "scenarios/x.yaml: teams.Red: team names must match [a-z][a-z0-9]* (they name ROS topics)");
  EXPECT_EQ(errorOf(kBase + "teams:\n  red:\n    vehicles:\n      - {start: [500, 10, 0]}\n"),
            "scenarios/x.yaml: teams.red.vehicles[0].start: start position is outside the area");
  EXPECT_EQ(errorOf(kBase + "obstacles: [{x: 10, y: 10, radius: 5}]\n" + kTeams),
            "scenarios/x.yaml: teams.red.vehicles[0].start: start position is inside obstacles[0]");
  EXPECT_EQ(errorOf(kBase + "obstacles: [{x: 10, y: 10}]\n" + kTeams),
            "scenarios/x.yaml: obstacles[0].radius: missing required field");
  EXPECT_EQ(errorOf(kBase + kTeams + "control: {heading_period: 0.05}\n"),
            "scenarios/x.yaml: control.heading_period: 0.05 s is not a whole multiple of the physics step dt = 0.02 s");
  EXPECT_EQ(errorOf(kBase + "teams:\n  red:\n    vehicles: []\n"),
            "scenarios/x.yaml: teams.red.vehicles: expected a non-empty list");
  EXPECT_EQ(errorOf(kBase + kTeams + "mission: 3\n"), "scenarios/x.yaml: mission: expected a mapping");
  EXPECT_EQ(errorOf(kBase + "area: {x_min: 0, x_max: 0, y_min: 0, y_max: 1}\n" + kTeams),
            "scenarios/x.yaml: area: duplicate field");
  EXPECT_EQ(errorOf("name: t\ntime_budget: 60\narea: {x_min: 0, x_max: 0, y_min: 0, y_max: 1}\n" + kTeams),
            "scenarios/x.yaml: area.x_max: must be greater than area.x_min");
  EXPECT_EQ(errorOf(""), "scenarios/x.yaml: the file is empty");
  const std::string syntax = errorOf("name: [unclosed\n");
  EXPECT_EQ(syntax.rfind("scenarios/x.yaml: line ", 0), 0u) << syntax;
  EXPECT_NE(syntax.find("YAML syntax error"), std::string::npos);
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

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}
