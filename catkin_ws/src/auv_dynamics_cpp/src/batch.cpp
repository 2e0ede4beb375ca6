#include "auv_dynamics_cpp/batch.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <thread>

namespace auv {

Batch::Batch(std::shared_ptr<const Scenario> scenario, const std::vector<std::uint64_t>& seeds,
             const WorldOptions& opt)
    : sc_(std::move(scenario)), nv_(static_cast<int>(sc_->vehicles.size())) {
  if (seeds.empty()) throw std::invalid_argument("a batch needs at least one seed");
  worlds_.reserve(seeds.size());
  for (std::uint64_t s : seeds) worlds_.emplace_back(sc_, s, opt);
}

void Batch::setCommands(const double* speed, const double* heading, const double* depth) {
  for (int s = 0; s < worlds(); ++s) {
    World& w = worlds_[s];
    for (int v = 0; v < nv_; ++v) {
      const std::size_t k = static_cast<std::size_t>(s) * nv_ + v;
      const double sp = speed[k];
      if (std::isnan(sp)) continue;
      const VehicleState& st = w.vehicle(v);
      const double hd = std::isnan(heading[k]) ? st.heading_cmd : heading[k];
      const double dp = std::isnan(depth[k]) ? st.depth_cmd : depth[k];
      w.setCommand(v, sp, hd, dp);
    }
  }
}

void Batch::step(int k, int threads) {
  if (k <= 0) return;
  const int n = worlds();
  threads = std::max(1, std::min(threads, n));
  if (threads == 1) {
    for (auto& w : worlds_) w.step(k);
    return;
  }
  std::vector<std::thread> pool;
  pool.reserve(threads);
  for (int t = 0; t < threads; ++t) {
    pool.emplace_back([this, t, threads, n, k]() {
      for (int s = t; s < n; s += threads) worlds_[s].step(k);
    });
  }
  for (auto& th : pool) th.join();
}

void Batch::reset(const std::vector<std::uint64_t>& seeds) {
  if (seeds.size() != worlds_.size()) throw std::invalid_argument("reset needs one seed per world");
  for (std::size_t s = 0; s < seeds.size(); ++s) worlds_[s].reset(seeds[s]);
}

}  // namespace auv
