// Vehicle model and controller unit tests (no world, no ROS).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

#include "auv_dynamics_cpp/incremental_pid.hpp"
#include "auv_dynamics_cpp/lanes.hpp"
#include "auv_dynamics_cpp/remus_model.hpp"
#include "auv_dynamics_cpp/rng.hpp"

using namespace auv;

namespace {

RemusState runOpenLoop(double thrust, double rudder, double seconds, double dt = 0.02) {
  RemusModel m;
  RemusState s;
  const int n = static_cast<int>(std::lround(seconds / dt));
  for (int k = 0; k < n; ++k) m.step(s, thrust, rudder, 0.0, dt);
  return s;
}

}  // namespace

TEST(RemusModel, SteadySurgeAtPresteroThrust) {
  // Prestero's propeller thrust of 3.86 N gives about 1.54 m/s.
  const RemusState s = runOpenLoop(3.86, 0.0, 200.0);
  EXPECT_NEAR(s.u, 1.54, 0.03 * 1.54);
  EXPECT_NEAR(s.v, 0.0, 1e-12);
  EXPECT_NEAR(s.r, 0.0, 1e-12);
  EXPECT_NEAR(s.thrust, 3.86, 1e-6);
}

TEST(RemusModel, TopSpeedAtFullThrust) {
  RemusModel m;
  const RemusState s = runOpenLoop(m.params().thrust_max, 0.0, 200.0);
  EXPECT_GE(s.u, 2.5);
  EXPECT_LE(s.u, 2.8);
}

TEST(RemusModel, PositiveRudderGivesNegativeYawRate) {
  RemusModel m;
  RemusState s;
  s.u = 1.5;
  s.thrust = 3.86;
  for (int k = 0; k < 250; ++k) m.step(s, 3.86, deg2rad(10.0), 0.0, 0.02);
  EXPECT_LT(s.r, -0.05);
  EXPECT_LT(s.yaw, 0.0);
}

TEST(RemusModel, ActuatorFirstOrderLag) {
  RemusModel m;
  RemusState s;
  for (int k = 0; k < 50; ++k) m.step(s, 10.0, 0.2, 0.0, 0.02);  // 1 s = one time constant
  EXPECT_NEAR(s.thrust, 10.0 * (1.0 - std::exp(-1.0)), 1e-6);
  EXPECT_NEAR(s.rudder, 0.2 * (1.0 - std::exp(-1.0)), 1e-8);
}

TEST(RemusModel, KinematicDepthRateLimit) {
  RemusModel m;
  RemusState s;
  for (int k = 0; k < 100; ++k) m.step(s, 0.0, 0.0, 10.0, 0.02);  // 2 s
  EXPECT_NEAR(s.depth, 1.0, 1e-9);                                // 0.5 m/s
  for (int k = 0; k < 1000; ++k) m.step(s, 0.0, 0.0, 3.0, 0.02);
  EXPECT_NEAR(s.depth, 3.0, 1e-12);
}

TEST(RemusModel, Rk4ConvergesWithStep) {
  // A turning manoeuvre integrated at 100 Hz and 50 Hz agrees to millimetres.
  auto run = [](double dt) {
    RemusModel m;
    RemusState s;
    s.u = 1.5;
    s.thrust = 3.6;
    const int n = static_cast<int>(std::lround(60.0 / dt));
    for (int k = 0; k < n; ++k) m.step(s, 6.0, deg2rad(k * dt < 30.0 ? 5.0 : -8.0), 0.0, dt);
    return s;
  };
  const RemusState a = run(0.01), b = run(0.02);
  EXPECT_LT(std::hypot(a.x - b.x, a.y - b.y), 1e-3);
}

TEST(IncrementalPid, VelocityFormMatchesDefinition) {
  IncrementalPid pid({2.0, 0.5, 0.25}, -100.0, 100.0, false);
  pid.reset(1.0);
  const double e[] = {1.0, 0.5, -0.25, 0.0};
  double u = 1.0, e1 = e[0], e2 = e[0];
  for (double ek : e) {
    u += 2.0 * (ek - e1) + 0.5 * ek + 0.25 * (ek - 2.0 * e1 + e2);
    EXPECT_NEAR(pid.update(ek), u, 1e-12);
    e2 = e1;
    e1 = ek;
  }
}

TEST(IncrementalPid, SaturatedOutputIsStored) {
  IncrementalPid pid({1.0, 1.0, 0.0}, -1.0, 1.0, false);
  pid.reset(0.0);
  for (int k = 0; k < 100; ++k) EXPECT_LE(pid.update(5.0), 1.0);
  EXPECT_DOUBLE_EQ(pid.output(), 1.0);
  // No wind-up: the first negative error moves the output off the limit at once.
  EXPECT_LT(pid.update(-0.5), 1.0 - 0.5);
}

TEST(IncrementalPid, AngularErrorAndDifferencesAreWrapped) {
  IncrementalPid a({20.0, 0.2, 0.8}, -10.0, 10.0, true), b({20.0, 0.2, 0.8}, -10.0, 10.0, true);
  a.reset(0.0);
  b.reset(0.0);
  // The same error sequence written with 2 pi offsets gives the same outputs.
  const double e[] = {0.1, 3.1, -3.1, 0.05};
  for (double ek : e) EXPECT_NEAR(a.update(ek), b.update(ek + 4.0 * kPi), 1e-9);
  // An error of 350 deg is a 10 deg error the other way.
  IncrementalPid c({1.0, 0.0, 0.0}, -10.0, 10.0, true);
  c.reset(0.0);
  c.update(0.0);
  EXPECT_NEAR(c.update(deg2rad(350.0)), deg2rad(-10.0), 1e-12);
}

TEST(Angles, WrapToHalfOpenInterval) {
  EXPECT_DOUBLE_EQ(wrapAngle(kPi), kPi);
  EXPECT_NEAR(wrapAngle(-kPi), kPi, 1e-15);
  EXPECT_NEAR(wrapAngle(3.0 * kPi), kPi, 1e-12);
  EXPECT_NEAR(wrapAngle(deg2rad(350.0)), deg2rad(-10.0), 1e-12);
  EXPECT_NEAR(wrapAngle(-deg2rad(190.0)), deg2rad(170.0), 1e-12);
}

// Units in the last place between a and the reference b.
double ulps(double a, double b) {
  if (a == b) return 0.0;
  return std::fabs(a - b) / (std::nextafter(std::fabs(b), INFINITY) - std::fabs(b));
}

TEST(LaneMath, SinCosWithinOneUlpOfTheCLibrary) {
  // Every angle the world feeds it (within a few turns), densely and at the
  // quadrant boundaries, scalar and in a pack.
  double worst = 0.0;
  for (int k = -400000; k <= 400000; ++k) {
    const double x = k * 2.5e-5 + (k % 7) * 1e-9;
    double s, c;
    sinCos(x, s, c);
    worst = std::max(worst, std::max(ulps(s, std::sin(x)), ulps(c, std::cos(x))));
    const Pack xp{x, -x, x + 1e-3, 0.5 * x};
    Pack sp, cp;
    sinCos(xp, sp, cp);
    ASSERT_EQ(0, std::memcmp(&s, &sp[0], sizeof s)) << x;
    ASSERT_EQ(0, std::memcmp(&c, &cp[0], sizeof c)) << x;
  }
  for (int q = -8; q <= 8; ++q) {
    const double x = q * kPi / 2;
    double s, c;
    sinCos(x, s, c);
    EXPECT_NEAR(s, std::sin(x), 1e-15);
    EXPECT_NEAR(c, std::cos(x), 1e-15);
  }
  EXPECT_LE(worst, 1.0);
}

TEST(LaneMath, WrapOnceMatchesWrapAngleOneTurnOut) {
  for (int k = -1000; k <= 1000; ++k) {
    const double a = k * (2.0 * kPi + 0.5) / 1000.0;
    EXPECT_NEAR(wrapOnce(a), wrapAngle(a), 1e-15) << a;
    EXPECT_GT(wrapOnce(a), -kPi);
    EXPECT_LE(wrapOnce(a), kPi);
  }
}

TEST(Lanes, PacksAndSingleLanesGiveTheSameBitsAsOneVehicleSteps) {
  // 11 vehicles in varied states, stepped as lane ranges that start and end
  // off the pack boundaries, against RemusModel::step one by one.
  RemusModel m;
  EnergyParams ep;
  ep.hotel_power = 15.0;
  ep.inv_efficiency = 2.0;
  ep.inv_capacity = 1.0 / 3.6e6;
  const int n = 11;
  VehicleLanes lanes(n);
  std::vector<RemusState> one(n);
  std::vector<double> energy(n);
  Rng rng(7);
  for (int i = 0; i < n; ++i) {
    RemusState& s = one[i];
    s.u = 2.5 * rng.uniform();
    s.v = 0.2 * (rng.uniform() - 0.5);
    s.r = 0.3 * (rng.uniform() - 0.5);
    s.x = 100.0 * rng.uniform();
    s.y = -100.0 * rng.uniform();
    s.yaw = kPi * (2.0 * rng.uniform() - 1.0);
    s.thrust = 12.0 * rng.uniform();
    s.rudder = 0.3 * (rng.uniform() - 0.5);
    s.depth = 5.0 * rng.uniform();
    energy[i] = i == 3 ? 0.0 : rng.uniform();
    lanes.u[i] = s.u;
    lanes.v[i] = s.v;
    lanes.r[i] = s.r;
    lanes.x[i] = s.x;
    lanes.y[i] = s.y;
    lanes.yaw[i] = s.yaw;
    lanes.thrust[i] = s.thrust;
    lanes.rudder[i] = s.rudder;
    lanes.depth[i] = s.depth;
    lanes.energy[i] = energy[i];
    lanes.thrust_cmd[i] = 10.0 * rng.uniform() - 2.0;
    lanes.rudder_cmd[i] = 0.6 * (rng.uniform() - 0.5);
    lanes.depth_cmd[i] = 10.0 * rng.uniform();
    lanes.live[i] = i == 5 ? 0.0 : 1.0;
  }
  const double dt = 0.02;
  for (int k = 0; k < 500; ++k) {
    // Ranges [0, 3), [3, 10), [10, 11) one step, [0, 11) the next.
    if (k % 2 == 0) {
      stepLanes(m, ep, dt, lanes, 0, 3);
      stepLanes(m, ep, dt, lanes, 3, 10);
      stepLanes(m, ep, dt, lanes, 10, 11);
    } else {
      stepLanes(m, ep, dt, lanes, 0, n);
    }
    for (int i = 0; i < n; ++i) {
      if (i == 5) continue;  // not alive: left alone
      m.step(one[i], lanes.thrust_cmd[i], lanes.rudder_cmd[i], lanes.depth_cmd[i], dt);
      if (energy[i] > 0.0) {
        const double power = ep.hotel_power + std::fabs(one[i].thrust * one[i].u) * ep.inv_efficiency;
        energy[i] = std::max(0.0, energy[i] - power * dt * ep.inv_capacity);
      }
    }
  }
  for (int i = 0; i < n; ++i) {
    const double a[] = {lanes.u[i],   lanes.v[i],      lanes.r[i],      lanes.x[i],     lanes.y[i],
                        lanes.yaw[i], lanes.thrust[i], lanes.rudder[i], lanes.depth[i], lanes.energy[i]};
    const RemusState& s = one[i];
    const double b[] = {s.u, s.v, s.r, s.x, s.y, s.yaw, s.thrust, s.rudder, s.depth, energy[i]};
    EXPECT_EQ(0, std::memcmp(a, b, sizeof a)) << "lane " << i;
  }
  EXPECT_EQ(lanes.energy[3], 0.0);  // an empty battery stays empty
}

TEST(LaneMath, WrapLaneHasTheBitsOfWrapAngle) {
  // Inside (-pi, pi], one and two turns out, the boundaries, and a pack
  // with a lane far out (wrapped lane by lane).
  std::vector<double> xs{kPi, -kPi, 3 * kPi, -3 * kPi, 5 * kPi, -5 * kPi, 0.0, -0.0, 1e6, -1e6};
  for (int k = -20000; k <= 20000; ++k) xs.push_back(k * 7.3e-4 + (k % 3) * 1e-12);
  for (std::size_t i = 0; i + 4 <= xs.size(); ++i) {
    const Pack p{xs[i], xs[i + 1], xs[i + 2], xs[i + 3]};
    const Pack w = wrapLane(p);
    for (int l = 0; l < 4; ++l) {
      const double a = wrapAngle(xs[i + l]), b = w[l];
      ASSERT_EQ(0, std::memcmp(&a, &b, sizeof a)) << xs[i + l];
    }
  }
}

TEST(Lanes, ControllerLanesGiveTheSameBitsAsOneControllerEach) {
  // 11 vehicles' speed and heading loops run as lane ranges off the pack
  // boundaries against IncrementalPid objects one by one: set-points that
  // cross +-pi, an empty battery (thrust 0, loop reset), a dead vehicle
  // (left alone), loops due on different steps.
  const int n = 11;
  LaneControl c;
  c.speed.gains = {15.0, 1.5, 1.2};
  c.speed.out_min = -5.0;
  c.speed.out_max = 12.0;
  c.heading.gains = {20.0, 0.2, 0.8};
  c.heading.out_min = -0.35;
  c.heading.out_max = 0.35;
  c.heading.angular = true;
  c.heading_rate_lead = 1.75;
  VehicleLanes lanes(n);
  std::vector<IncrementalPid> speed(n, IncrementalPid(c.speed.gains, -5.0, 12.0, false)),
      heading(n, IncrementalPid(c.heading.gains, -0.35, 0.35, true));
  std::vector<double> thrust(n, 0.0), rudder(n, 0.0);
  Rng rng(9);
  for (int i = 0; i < n; ++i) {
    lanes.live[i] = i == 5 ? 0.0 : 1.0;
    lanes.energy[i] = i == 3 ? 0.0 : 1.0;
    lanes.speed_out[i] = 4.0;
    speed[i].reset(4.0);
    heading[i].reset(0.0);
  }
  for (int k = 0; k < 400; ++k) {
    for (int i = 0; i < n; ++i) {
      lanes.u[i] = 2.5 * rng.uniform();
      lanes.yaw[i] = kPi * (2.0 * rng.uniform() - 1.0);
      lanes.r[i] = 0.6 * (rng.uniform() - 0.5);
      if (k % 7 == 0) {
        lanes.speed_cmd[i] = 2.5 * rng.uniform();
        lanes.heading_cmd[i] = kPi * (2.0 * rng.uniform() - 1.0);
      }
    }
    const bool speed_due = k % 3 == 0, heading_due = k % 2 == 0;
    if (k % 2 == 0) {
      controlLanes(c, lanes, 0, 3, speed_due, heading_due);
      controlLanes(c, lanes, 3, 10, speed_due, heading_due);
      controlLanes(c, lanes, 10, 11, speed_due, heading_due);
    } else {
      controlLanes(c, lanes, 0, n, speed_due, heading_due);
    }
    for (int i = 0; i < n; ++i) {
      if (i == 5) continue;
      if (speed_due) {
        if (i == 3) {
          speed[i].reset(0.0);
          thrust[i] = 0.0;
        } else {
          thrust[i] = speed[i].update(lanes.speed_cmd[i] - lanes.u[i]);
        }
      }
      if (heading_due)
        rudder[i] = -heading[i].update(lanes.heading_cmd[i] - lanes.yaw[i] - c.heading_rate_lead * lanes.r[i]);
    }
    for (int i = 0; i < n; ++i) {
      const double a[] = {lanes.thrust_cmd[i], lanes.rudder_cmd[i]};
      const double b[] = {i == 5 ? 0.0 : thrust[i], i == 5 ? 0.0 : rudder[i]};
      ASSERT_EQ(0, std::memcmp(a, b, sizeof a)) << "lane " << i << " step " << k;
    }
  }
}

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}
