// S independent worlds of the same scenario, each with its own seed, stepped
// together (optionally on several threads). The integrated state of all S x V
// vehicles is one structure of arrays (lanes.hpp), world-major, so the
// physics of a step runs as one SIMD loop over the vehicles of many worlds
// (blocks of about 64 lanes, each block taken through all k steps before the
// next, so that its state stays in the caches); controllers, collisions,
// sonar and coverage run world by world between the physics steps.
// Worlds never share state and every lane's arithmetic is the same whatever
// range it is computed in, so the result does not depend on the thread
// count. Arrays are world-major: element (s, v) of an S x V array is at
// s * V + v.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "auv_dynamics_cpp/lanes.hpp"
#include "auv_dynamics_cpp/world.hpp"

namespace auv {

class Batch {
 public:
  Batch(std::shared_ptr<const Scenario> scenario, const std::vector<std::uint64_t>& seeds,
        const WorldOptions& opt = WorldOptions());

  int worlds() const { return static_cast<int>(worlds_.size()); }
  int vehicles() const { return nv_; }
  World& world(int s) { return worlds_[s]; }
  const World& world(int s) const { return worlds_[s]; }
  const Scenario& scenario() const { return *sc_; }
  // Every vehicle's state; world s, vehicle v is lane s * vehicles() + v.
  const VehicleLanes& lanes() const { return *lanes_; }
  // Every world's coverage counts: world s, team t is grid s * T + t, each
  // world(s).coverage(t).cells() counts, row-major (one array for the batch).
  const std::uint16_t* coverageCounts() const { return coverage_->counts(); }

  // S x V arrays; a NaN speed leaves that vehicle's command untouched
  // (and does not refresh its hold timer); NaN heading or depth keep the
  // vehicle's current heading or depth set-point.
  void setCommands(const double* speed, const double* heading, const double* depth);

  // Advances every world by k physics steps using up to `threads` threads
  // (each takes a contiguous range of worlds).
  void step(int k, int threads = 1);

  // Restarts every world; seeds.size() must equal worlds().
  void reset(const std::vector<std::uint64_t>& seeds);

 private:
  void stepWorlds(int first, int last, int k);

  std::shared_ptr<const Scenario> sc_;
  int nv_ = 0;
  std::unique_ptr<VehicleLanes> lanes_;      // heap-held: the worlds point into it
  std::unique_ptr<CoverageStore> coverage_;  // every world's grids, world by world, team by team
  std::vector<World> worlds_;
};

}  // namespace auv
