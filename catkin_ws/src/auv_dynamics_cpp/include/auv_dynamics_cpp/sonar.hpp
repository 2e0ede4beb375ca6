// Omnidirectional sonar with a contact table per observer.
//
// At every sonar update (period sensors.update_period) each live observer
// checks every other live vehicle (centre distance) and every obstacle
// (distance to its edge) against sonar_range. An in-range target that is not
// held is acquired with probability 1 - (1 - p)^period, p being
// detection_prob_per_s. A held contact accumulates held time while it stays in
// range and is dropped as soon as it leaves the range or is destroyed. After
// classification_dwell seconds of holding, its kind becomes OBSTACLE, FRIEND
// (same team) or ENEMY; before that it is UNKNOWN.
#pragma once

#include <algorithm>
#include <cstdint>
#include <vector>

namespace auv {

enum ContactKind : std::uint8_t { kUnknown = 0, kObstacle = 1, kFriend = 2, kEnemy = 3 };

struct Contact {
  std::int32_t vehicle = -1;   // target vehicle index, or -1
  std::int32_t obstacle = -1;  // target obstacle index, or -1
  std::uint8_t kind = kUnknown;
  double range = 0.0;    // m; to the obstacle's edge for obstacles
  double bearing = 0.0;  // rad, absolute (ENU), observer -> target centre
  double x = 0.0, y = 0.0;
  double radius = 0.0;  // obstacle radius, 0 for vehicles
  double held_time = 0.0;
};

class SonarTracker {
 public:
  void resize(int vehicles, int obstacles) {
    nv_ = vehicles;
    no_ = obstacles;
    words_ = (vehicles + obstacles + 63) / 64;
    held_.assign(static_cast<std::size_t>(vehicles) * (vehicles + obstacles), -1);
    sets_.assign(static_cast<std::size_t>(vehicles) * words_, 0);
  }
  void clear() {
    std::fill(held_.begin(), held_.end(), -1);
    std::fill(sets_.begin(), sets_.end(), 0);
  }
  int targets() const { return nv_ + no_; }
  // Number of sonar updates observer i has held target j since acquiring it
  // (vehicles first, then obstacles), or -1 when not held. Held time is this
  // count times the sonar period, so it is exact.
  std::int32_t held(int i, int j) const { return held_[static_cast<std::size_t>(i) * (nv_ + no_) + j]; }
  std::int32_t& held(int i, int j) { return held_[static_cast<std::size_t>(i) * (nv_ + no_) + j]; }
  // Observer i's held targets as a bit set of words() words: bit j % 64 of
  // word j / 64 is set exactly while held(i, j) >= 0 (the callers keep the
  // two in step), so the held targets are found, in index order, without a
  // look at the others.
  int words() const { return words_; }
  std::uint64_t* heldSet(int i) { return &sets_[static_cast<std::size_t>(i) * words_]; }
  const std::uint64_t* heldSet(int i) const { return &sets_[static_cast<std::size_t>(i) * words_]; }
  int heldCount(int i) const {
    int n = 0;
    for (int w = 0; w < words_; ++w) n += __builtin_popcountll(heldSet(i)[w]);
    return n;
  }
  // Calls f(j) for every target j observer i holds, in index order.
  template <typename F>
  void forEachHeld(int i, F f) const {
    const std::uint64_t* set = heldSet(i);
    for (int w = 0; w < words_; ++w)
      for (std::uint64_t b = set[w]; b != 0; b &= b - 1) f(64 * w + __builtin_ctzll(b));
  }
  // Observer i drops every contact; every observer drops target j.
  void dropObserver(int i) {
    forEachHeld(i, [&](int j) { held(i, j) = -1; });
    std::fill(heldSet(i), heldSet(i) + words_, 0);
  }
  void dropTarget(int j) {
    for (int i = 0; i < nv_; ++i) {
      held(i, j) = -1;
      heldSet(i)[j / 64] &= ~(std::uint64_t{1} << (j % 64));
    }
  }

 private:
  int nv_ = 0, no_ = 0, words_ = 0;
  std::vector<std::int32_t> held_;
  std::vector<std::uint64_t> sets_;
};

}  // namespace auv
