#include "auv_dynamics_cpp/batch.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <thread>

namespace auv {

Batch::Batch(std::shared_ptr<const Scenario> scenario, const std::vector<std::uint64_t>& seeds, const WorldOptions& opt)
    : sc_(std::move(scenario)), nv_(static_cast<int>(sc_->vehicles.size())) {
  if (seeds.empty()) throw std::invalid_argument("a batch needs at least one seed");
  lanes_ = std::make_unique<VehicleLanes>(seeds.size() * static_cast<std::size_t>(nv_));
  const std::size_t teams = sc_->teams.size();
  coverage_ =
      std::make_unique<CoverageStore>(seeds.size() * teams, CoverageGrid::cellsFor(sc_->area, sc_->coverage.cell_size));
  worlds_.reserve(seeds.size());
  for (std::size_t s = 0; s < seeds.size(); ++s)
    worlds_.emplace_back(sc_, seeds[s], opt, *lanes_, s * static_cast<std::size_t>(nv_), coverage_.get(), s * teams);
}

void Batch::setCommands(const double* speed, const double* heading, const double* depth) {
  for (int s = 0; s < worlds(); ++s) {
    World& w = worlds_[s];
    for (int v = 0; v < nv_; ++v) {
      const std::size_t k = static_cast<std::size_t>(s) * nv_ + v;
      if (std::isnan(speed[k])) continue;
      w.setCommand(v, speed[k], heading[k], depth[k]);  // NaN heading or depth: kept
    }
  }
}

void Batch::stepWorlds(int first, int last, int k) {
  // Blocks of worlds with about kBlockLanes vehicles go through all k steps
  // one block after the other: a block's lanes, books and recently swept
  // coverage cells stay in the caches from one step to the next, and the
  // physics loop still runs over many packs at once. Worlds are independent,
  // so the blocking changes nothing in the results.
  constexpr int kBlockLanes = 64;
  const int per_block = std::max(1, kBlockLanes / std::max(1, nv_));
  const World& w0 = worlds_[first];
  for (int b0 = first; b0 < last; b0 += per_block) {
    const int b1 = std::min(last, b0 + per_block);
    const std::size_t begin = static_cast<std::size_t>(b0) * nv_, end = static_cast<std::size_t>(b1) * nv_;
    for (int n = 0; n < k; ++n) {
      // The controllers run over the whole block when its worlds are at the
      // same step (as they are unless one was reset on its own).
      bool lockstep = true;
      for (int s = b0; s < b1; ++s) {
        worlds_[s].holdStep();
        lockstep &= worlds_[s].stepCount() == worlds_[b0].stepCount();
      }
      if (lockstep) {
        controlLanes(w0.control(), *lanes_, begin, end, worlds_[b0].speedDue(), worlds_[b0].headingDue());
      } else {
        for (int s = b0; s < b1; ++s) {
          const std::size_t first = static_cast<std::size_t>(s) * nv_;
          controlLanes(w0.control(), *lanes_, first, first + nv_, worlds_[s].speedDue(), worlds_[s].headingDue());
        }
      }
      stepLanes(w0.model(), w0.energyParams(), w0.dt(), *lanes_, begin, end);
      for (int s = b0; s < b1; ++s) worlds_[s].endStep();
    }
  }
}

void Batch::step(int k, int threads) {
  if (k <= 0) return;
  const int n = worlds();
  threads = std::max(1, std::min(threads, n));
  if (threads == 1) {
    stepWorlds(0, n, k);
    return;
  }
  std::vector<std::thread> pool;
  pool.reserve(threads);
  for (int t = 0; t < threads; ++t) {
    const int first = static_cast<int>(static_cast<long long>(n) * t / threads);
    const int last = static_cast<int>(static_cast<long long>(n) * (t + 1) / threads);
    pool.emplace_back([this, first, last, k]() { stepWorlds(first, last, k); });
  }
  for (auto& th : pool) th.join();
}

void Batch::reset(const std::vector<std::uint64_t>& seeds) {
  if (seeds.size() != worlds_.size()) throw std::invalid_argument("reset needs one seed per world");
  for (std::size_t s = 0; s < seeds.size(); ++s) worlds_[s].reset(seeds[s]);
}

}  // namespace auv
