#include "auv_dynamics_cpp/coverage.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace auv {

CoverageGrid::CoverageGrid(const Area& area, double cell_size)
    : cell_(cell_size), x0_(area.x_min), y0_(area.y_min) {
  nx_ = std::max(1, static_cast<int>(std::ceil((area.x_max - area.x_min) / cell_size - 1e-9)));
  ny_ = std::max(1, static_cast<int>(std::ceil((area.y_max - area.y_min) / cell_size - 1e-9)));
  count_.assign(static_cast<std::size_t>(nx_) * ny_, 0);
  last_vehicle_.assign(count_.size(), -1);
  last_time_.assign(count_.size(), 0.0f);
}

void CoverageGrid::clear() {
  std::fill(count_.begin(), count_.end(), 0);
  std::fill(last_vehicle_.begin(), last_vehicle_.end(), -1);
  std::fill(last_time_.begin(), last_time_.end(), 0.0f);
  covered_ = overlap_ = 0;
  visits_ = 0;
}

inline void CoverageGrid::visit(int c, int vehicle, double t, double revisit_time) {
  if (last_vehicle_[c] == vehicle && t - last_time_[c] < revisit_time) {
    last_time_[c] = static_cast<float>(t);
    return;
  }
  last_vehicle_[c] = vehicle;
  last_time_[c] = static_cast<float>(t);
  std::uint16_t& n = count_[c];
  if (n == 0) ++covered_;
  if (n == 1) ++overlap_;
  if (n < std::numeric_limits<std::uint16_t>::max()) ++n;
  ++visits_;
}

namespace {

// x-interval where the horizontal line y = yc crosses triangle (p0, p1, p2).
// Returns false if the line misses the triangle.
inline bool rowSpan(const double* px, const double* py, double yc, double& lo, double& hi) {
  lo = std::numeric_limits<double>::infinity();
  hi = -lo;
  bool any = false;
  for (int e = 0; e < 3; ++e) {
    const int f = (e + 1) % 3;
    const double ya = py[e], yb = py[f];
    if ((yc < std::min(ya, yb)) || (yc > std::max(ya, yb))) continue;
    double x;
    if (ya == yb) {
      // Horizontal edge on the line: both ends are on it.
      lo = std::min(lo, std::min(px[e], px[f]));
      hi = std::max(hi, std::max(px[e], px[f]));
      any = true;
      continue;
    }
    x = px[e] + (yc - ya) * (px[f] - px[e]) / (yb - ya);
    lo = std::min(lo, x);
    hi = std::max(hi, x);
    any = true;
  }
  return any;
}

}  // namespace

void CoverageGrid::sweep(int vehicle, double a0x, double a0y, double b0x, double b0y, double b1x,
                         double b1y, double a1x, double a1y, double t, double revisit_time) {
  // Two triangles sharing the diagonal a0-b1; per cell row the union of their
  // spans (exact for a convex quadrilateral).
  const double tx[2][3] = {{a0x, b0x, b1x}, {a0x, b1x, a1x}};
  const double ty[2][3] = {{a0y, b0y, b1y}, {a0y, b1y, a1y}};
  const double ymin = std::min(std::min(a0y, b0y), std::min(a1y, b1y));
  const double ymax = std::max(std::max(a0y, b0y), std::max(a1y, b1y));
  const double inv = 1.0 / cell_;
  // Rows whose centre y0 + (j + 0.5) c lies in [ymin, ymax].
  int j0 = static_cast<int>(std::ceil((ymin - y0_) * inv - 0.5));
  int j1 = static_cast<int>(std::floor((ymax - y0_) * inv - 0.5));
  j0 = std::max(j0, 0);
  j1 = std::min(j1, ny_ - 1);
  for (int j = j0; j <= j1; ++j) {
    const double yc = y0_ + (j + 0.5) * cell_;
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (int k = 0; k < 2; ++k) {
      double l, h;
      if (rowSpan(tx[k], ty[k], yc, l, h)) {
        lo = std::min(lo, l);
        hi = std::max(hi, h);
      }
    }
    if (!(hi >= lo)) continue;
    int i0 = static_cast<int>(std::ceil((lo - x0_) * inv - 0.5));
    int i1 = static_cast<int>(std::floor((hi - x0_) * inv - 0.5));
    i0 = std::max(i0, 0);
    i1 = std::min(i1, nx_ - 1);
    const int row = j * nx_;
    for (int i = i0; i <= i1; ++i) visit(row + i, vehicle, t, revisit_time);
  }
}

}  // namespace auv
