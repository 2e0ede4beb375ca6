#include "auv_dynamics_cpp/coverage.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace auv {

CoverageGrid::CoverageGrid(const Area& area, double cell_size) : cell_(cell_size), x0_(area.x_min), y0_(area.y_min) {
  nx_ = std::max(1, static_cast<int>(std::ceil((area.x_max - area.x_min) / cell_size - 1e-9)));
  ny_ = std::max(1, static_cast<int>(std::ceil((area.y_max - area.y_min) / cell_size - 1e-9)));
  cell_state_.assign(static_cast<std::size_t>(nx_) * ny_, Cell());
}

void CoverageGrid::clear() {
  std::fill(cell_state_.begin(), cell_state_.end(), Cell());
  covered_ = overlap_ = 0;
  visits_ = 0;
}

std::vector<std::uint16_t> CoverageGrid::counts() const {
  std::vector<std::uint16_t> out(cell_state_.size());
  copyCounts(out.data());
  return out;
}

void CoverageGrid::copyCounts(std::uint16_t* out) const {
  for (std::size_t c = 0; c < cell_state_.size(); ++c) out[c] = cell_state_[c].count;
}

void CoverageGrid::visit(int c, int vehicle, double t, double revisit_time) {
  Cell& cell = cell_state_[c];
  if (cell.last_vehicle == vehicle && t - cell.last_time < revisit_time) {
    cell.last_time = static_cast<float>(t);
    return;
  }
  cell.last_vehicle = static_cast<std::int16_t>(vehicle);
  cell.last_time = static_cast<float>(t);
  std::uint16_t& n = cell.count;
  if (n == 0) ++covered_;
  if (n == 1) ++overlap_;
  if (n < std::numeric_limits<std::uint16_t>::max()) ++n;
  ++visits_;
}

namespace {

// ceil and floor to int by truncation (std::ceil and std::floor are calls
// without SSE4.1); arguments are first clamped into +-1e9, which the callers
// clamp to the grid anyway. NaN gives the lower bound.
inline int floorToInt(double v) {
  v = v > -1e9 ? (v < 1e9 ? v : 1e9) : -1e9;
  const int t = static_cast<int>(v);
  return t - (static_cast<double>(t) > v);
}
inline int ceilToInt(double v) {
  v = v > -1e9 ? (v < 1e9 ? v : 1e9) : -1e9;
  const int t = static_cast<int>(v);
  return t + (static_cast<double>(t) < v);
}

// One edge of the swept polygon in sweep-line coordinates: a line at
// a = const within [a_lo, a_hi] meets it over [lo, hi] with
// lo = b_lo + (a - a0) slope, hi = b_hi + (a - a0) slope: a point
// (b_lo = b_hi) for a slanted edge, its whole extent for one parallel to
// the lines (slope 0). Branch-free, so that the per-line loop does not
// mispredict.
struct Edge {
  double a_lo, a_hi, a0, b_lo, b_hi, slope;
};

inline Edge makeEdge(double pa, double pb, double qa, double qb) {
  Edge e;
  e.a_lo = std::min(pa, qa);
  e.a_hi = std::max(pa, qa);
  e.a0 = pa;
  if (pa == qa) {
    e.slope = 0.0;
    e.b_lo = std::min(pb, qb);
    e.b_hi = std::max(pb, qb);
  } else {
    e.slope = (qb - pb) / (qa - pa);
    e.b_lo = e.b_hi = pb;
  }
  return e;
}

}  // namespace

void CoverageGrid::sweep(int vehicle, double a0x, double a0y, double b0x, double b0y, double b1x, double b1y,
                         double a1x, double a1y, double t, double revisit_time) {
  std::vector<std::int32_t> cells;
  cellsIn(a0x, a0y, b0x, b0y, b1x, b1y, a1x, a1y, cells);
  for (std::int32_t c : cells) visit(c, vehicle, t, revisit_time);
}

void CoverageGrid::cellsIn(double a0x, double a0y, double b0x, double b0y, double b1x, double b1y, double a1x,
                           double a1y, std::vector<std::int32_t>& cells) const {
  // Cells whose centre lies in the polygon (a0, b0, b1, a1), found line by
  // line: per line of cell centres, the interval between the outermost
  // crossings of its four sides and of the diagonal a0-b1 (exact for a
  // convex quadrilateral; for a folded one, in a sharp turn, the hull of
  // the two triangles on either side of the diagonal). The lines run along
  // rows or along columns, whichever the polygon spans fewer of: a swath
  // moving 0.3 m per update across 10 m cells crosses 10 rows or 10
  // columns one way and 0 or 1 the other.
  const double xmin = std::min(std::min(a0x, b0x), std::min(a1x, b1x));
  const double xmax = std::max(std::max(a0x, b0x), std::max(a1x, b1x));
  const double ymin = std::min(std::min(a0y, b0y), std::min(a1y, b1y));
  const double ymax = std::max(std::max(a0y, b0y), std::max(a1y, b1y));
  const double inv = 1.0 / cell_;
  // Lines of centres inside [lo, hi] along an axis of origin o and n cells.
  auto lines = [inv](double lo, double hi, double o, int n, int& k0, int& k1) {
    k0 = std::max(ceilToInt((lo - o) * inv - 0.5), 0);
    k1 = std::min(floorToInt((hi - o) * inv - 0.5), n - 1);
  };
  int j0, j1, i0, i1;
  lines(ymin, ymax, y0_, ny_, j0, j1);
  lines(xmin, xmax, x0_, nx_, i0, i1);
  if (j1 < j0 || i1 < i0) return;
  const bool by_rows = (j1 - j0) <= (i1 - i0);
  // Sweep axis a (y for rows, x for columns), span axis b.
  const double pa[4] = {by_rows ? a0y : a0x, by_rows ? b0y : b0x, by_rows ? b1y : b1x, by_rows ? a1y : a1x};
  const double pb[4] = {by_rows ? a0x : a0y, by_rows ? b0x : b0y, by_rows ? b1x : b1y, by_rows ? a1x : a1y};
  const Edge edges[5] = {makeEdge(pa[0], pb[0], pa[1], pb[1]), makeEdge(pa[1], pb[1], pa[2], pb[2]),
                         makeEdge(pa[2], pb[2], pa[3], pb[3]), makeEdge(pa[3], pb[3], pa[0], pb[0]),
                         makeEdge(pa[0], pb[0], pa[2], pb[2])};
  const int k0 = by_rows ? j0 : i0, k1 = by_rows ? j1 : i1;
  const double oa = by_rows ? y0_ : x0_, ob = by_rows ? x0_ : y0_;
  const int nb = by_rows ? nx_ : ny_;
  const int stride_a = by_rows ? nx_ : 1, stride_b = by_rows ? 1 : nx_;
  for (int k = k0; k <= k1; ++k) {
    const double ac = oa + (k + 0.5) * cell_;
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (const Edge& e : edges) {
      const bool on = ac >= e.a_lo && ac <= e.a_hi;
      const double d = (ac - e.a0) * e.slope;
      const double el = e.b_lo + d, eh = e.b_hi + d;
      lo = on && el < lo ? el : lo;
      hi = on && eh > hi ? eh : hi;
    }
    if (!(hi >= lo)) continue;
    int m0, m1;
    lines(lo, hi, ob, nb, m0, m1);
    const int base = k * stride_a;
    for (int m = m0; m <= m1; ++m) {
      const int c = base + m * stride_b;
      __builtin_prefetch(&cell_state_[c], 1);
      cells.push_back(c);
    }
  }
}

}  // namespace auv
