#include "auv_dynamics_cpp/coverage.hpp"

#include <sys/mman.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <new>

namespace auv {

namespace {

// Huge pages are 2 MB on x86-64; a buffer of at least that size is aligned
// to them so that the system can back it with huge pages. Smaller ones (a
// batch of a few worlds) are plain cache-line-aligned allocations.
constexpr std::size_t kHugePage = std::size_t{2} << 20;
constexpr std::size_t kCacheLine = 64;

template <typename T>
T* gridArray(std::size_t n) {
  const std::size_t bytes = std::max<std::size_t>(n * sizeof(T), 1);
  const bool huge = bytes >= kHugePage;
  const std::size_t align = huge ? kHugePage : kCacheLine;
  const std::size_t rounded = (bytes + align - 1) / align * align;
  void* p = std::aligned_alloc(align, rounded);
  if (!p) throw std::bad_alloc();
#ifdef MADV_HUGEPAGE
  if (huge) madvise(p, rounded, MADV_HUGEPAGE);  // a hint: without huge pages the grids work the same
#endif
  return static_cast<T*>(p);
}

}  // namespace

CoverageStore::CoverageStore(std::size_t grids, std::size_t cells) : cells_(cells) {
  slots_ = gridArray<CoverageSlot>(grids * cells);
  try {
    counts_ = gridArray<std::uint16_t>(grids * cells);
  } catch (...) {
    std::free(slots_);
    throw;
  }
  std::fill(slots_, slots_ + grids * cells, CoverageSlot());
  std::fill(counts_, counts_ + grids * cells, std::uint16_t{0});
}

CoverageStore::~CoverageStore() {
  std::free(slots_);
  std::free(counts_);
}

std::size_t CoverageGrid::cellsFor(const Area& area, double cell_size) {
  const int nx = std::max(1, static_cast<int>(std::ceil((area.x_max - area.x_min) / cell_size - 1e-9)));
  const int ny = std::max(1, static_cast<int>(std::ceil((area.y_max - area.y_min) / cell_size - 1e-9)));
  return static_cast<std::size_t>(nx) * ny;
}

CoverageGrid::CoverageGrid(const Area& area, double cell_size) : CoverageGrid(area, cell_size, nullptr, nullptr) {}

CoverageGrid::CoverageGrid(const Area& area, double cell_size, CoverageSlot* slots, std::uint16_t* counts)
    : cell_(cell_size), inv_cell_(1.0 / cell_size), x0_(area.x_min), y0_(area.y_min) {
  nx_ = std::max(1, static_cast<int>(std::ceil((area.x_max - area.x_min) / cell_size - 1e-9)));
  ny_ = std::max(1, static_cast<int>(std::ceil((area.y_max - area.y_min) / cell_size - 1e-9)));
  n_ = static_cast<std::size_t>(nx_) * ny_;
  if (slots && counts) {
    slots_ = slots;
    counts_ = counts;
  } else {
    own_slots_.assign(n_, CoverageSlot());
    own_counts_.assign(n_, 0);
    slots_ = own_slots_.data();
    counts_ = own_counts_.data();
  }
  clear();
}

CoverageGrid& CoverageGrid::operator=(const CoverageGrid& o) {
  if (this == &o) return *this;
  nx_ = o.nx_;
  ny_ = o.ny_;
  n_ = o.n_;
  cell_ = o.cell_;
  inv_cell_ = o.inv_cell_;
  x0_ = o.x0_;
  y0_ = o.y0_;
  own_slots_ = o.own_slots_;
  own_counts_ = o.own_counts_;
  // A grid of a store shares the store's cells; one of its own gets a copy.
  slots_ = o.own_slots_.empty() ? o.slots_ : own_slots_.data();
  counts_ = o.own_counts_.empty() ? o.counts_ : own_counts_.data();
  covered_ = o.covered_;
  overlap_ = o.overlap_;
  visits_ = o.visits_;
  return *this;
}

void CoverageGrid::clear() {
  std::fill(slots_, slots_ + n_, CoverageSlot());
  std::fill(counts_, counts_ + n_, std::uint16_t{0});
  covered_ = overlap_ = 0;
  visits_ = 0;
}

std::vector<std::uint16_t> CoverageGrid::counts() const { return std::vector<std::uint16_t>(counts_, counts_ + n_); }

void CoverageGrid::copyCounts(std::uint16_t* out) const { std::copy(counts_, counts_ + n_, out); }

namespace {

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

void CoverageGrid::cellsOnLines(double a0x, double a0y, double b0x, double b0y, double b1x, double b1y, double a1x,
                                double a1y, int j0, int j1, int i0, int i1, std::vector<std::int32_t>& cells) const {
  // Cells whose centre lies in the polygon (a0, b0, b1, a1), found line by
  // line: per line of cell centres, the interval between the outermost
  // crossings of its four sides and of the diagonal a0-b1 (exact for a
  // convex quadrilateral; for a folded one, in a sharp turn, the hull of
  // the two triangles on either side of the diagonal). The lines run along
  // rows or along columns, whichever the polygon spans fewer of: a swath
  // moving 0.3 m per update across 10 m cells crosses 10 rows or 10
  // columns one way and 0 or 1 the other. [j0, j1] and [i0, i1] are the
  // rows and columns of centres within its bounding box (cellsIn).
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
      __builtin_prefetch(&slots_[c], 1);
      __builtin_prefetch(&counts_[c], 1);
      cells.push_back(c);
    }
  }
}

}  // namespace auv
