// Per-team coverage grid with visit counts.
//
// Between two coverage updates a vehicle's swath (a segment of half-width w
// across its track, centred on the vehicle) sweeps the quadrilateral between
// its previous and current positions. Every cell whose centre lies in that
// quadrilateral is swept. A sweep adds one visit to the cell unless the same
// vehicle was the last to sweep it less than `revisit_time` ago (this removes
// the double sweep on the inside of a turn and the shared edge of consecutive
// updates). So a straight pass over a cell counts 1, a second pass by another
// vehicle (or by the same one later) counts 2: overlap.
//
// Cells are row-major, row j covering y in [y_min + j c, y_min + (j+1) c),
// column i covering x in [x_min + i c, x_min + (i+1) c): the layout of
// nav_msgs/OccupancyGrid with its origin at (x_min, y_min).
// Storage. A grid keeps each cell's visit count in one array (uint16,
// row-major) and who swept it last, and when, in another (8 bytes a cell,
// read at every sweep). Either array is its own or part of a CoverageStore
// that holds the grids of every world of a batch in two buffers (world by
// world, team by team): the counts of a whole batch are then one array that
// can be read without a copy, and buffers of 2 MB or more sit on huge pages
// where the system grants them, so that sweeps over hundreds of worlds do
// not miss the TLB at every cell.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "auv_dynamics_cpp/scenario.hpp"

namespace auv {

// Who swept a cell last, and when.
struct CoverageSlot {
  std::int16_t last_vehicle = -1;  // scenarios have at most 4096 vehicles
  float last_time = 0.0f;
};

// The grids of `grids` worlds x teams, `cells` cells each, in two buffers.
class CoverageStore {
 public:
  CoverageStore(std::size_t grids, std::size_t cells);
  ~CoverageStore();
  CoverageStore(const CoverageStore&) = delete;
  CoverageStore& operator=(const CoverageStore&) = delete;
  CoverageSlot* slots(std::size_t grid) { return slots_ + grid * cells_; }
  std::uint16_t* counts(std::size_t grid) { return counts_ + grid * cells_; }
  const std::uint16_t* counts() const { return counts_; }
  std::size_t cells() const { return cells_; }

 private:
  std::size_t cells_ = 0;
  CoverageSlot* slots_ = nullptr;
  std::uint16_t* counts_ = nullptr;
};

class CoverageGrid {
 public:
  CoverageGrid() = default;
  CoverageGrid(const Area& area, double cell_size);
  // A grid whose cells are the given arrays (of cellsFor(area, cell_size) cells, kept alive by the caller).
  CoverageGrid(const Area& area, double cell_size, CoverageSlot* slots, std::uint16_t* counts);
  CoverageGrid(const CoverageGrid& o) { *this = o; }
  CoverageGrid& operator=(const CoverageGrid& o);

  static std::size_t cellsFor(const Area& area, double cell_size);

  void clear();

  // Sweeps the quadrilateral (a0, b0, b1, a1) for vehicle `vehicle` at time t.
  void sweep(int vehicle, double a0x, double a0y, double b0x, double b0y, double b1x, double b1y, double a1x,
             double a1y, double t, double revisit_time);
  // The same in two halves, so that a caller sweeping for several vehicles
  // can first find every cell (appended to `cells`, each prefetched) and
  // then visit them in the same order, the memory accesses overlapping.
  // Most quadrilaterals of a coverage update are thin slivers between no
  // two lines of cell centres: those return at once, here, inline.
  inline void cellsIn(double a0x, double a0y, double b0x, double b0y, double b1x, double b1y, double a1x, double a1y,
                      std::vector<std::int32_t>& cells) const;
  inline void visit(int cell, int vehicle, double t, double revisit_time);

  int nx() const { return nx_; }
  int ny() const { return ny_; }
  double cellSize() const { return cell_; }
  double xMin() const { return x0_; }
  double yMin() const { return y0_; }
  // Visit counts, row-major.
  std::vector<std::uint16_t> counts() const;
  void copyCounts(std::uint16_t* out) const;
  const std::uint16_t* countData() const { return counts_; }
  std::size_t cells() const { return n_; }
  std::size_t coveredCells() const { return covered_; }  // count >= 1
  std::size_t overlapCells() const { return overlap_; }  // count >= 2
  std::uint64_t totalVisits() const { return visits_; }
  // Fraction of the grid's cells visited at least once.
  double coveredFraction() const { return cells() ? double(covered_) / double(cells()) : 0.0; }
  // Fraction of the visited cells visited more than once.
  double overlapFraction() const { return covered_ ? double(overlap_) / double(covered_) : 0.0; }

 private:
  void cellsOnLines(double a0x, double a0y, double b0x, double b0y, double b1x, double b1y, double a1x, double a1y,
                    int j0, int j1, int i0, int i1, std::vector<std::int32_t>& cells) const;
  // The lines of cell centres inside [lo, hi] along an axis of origin o and n cells.
  inline void lines(double lo, double hi, double o, int n, int& k0, int& k1) const;

  int nx_ = 0, ny_ = 0;
  std::size_t n_ = 0;
  double cell_ = 1.0, inv_cell_ = 1.0, x0_ = 0.0, y0_ = 0.0;
  std::vector<CoverageSlot> own_slots_;  // empty when the cells are a CoverageStore's
  std::vector<std::uint16_t> own_counts_;
  CoverageSlot* slots_ = nullptr;
  std::uint16_t* counts_ = nullptr;
  std::size_t covered_ = 0, overlap_ = 0;
  std::uint64_t visits_ = 0;
};

namespace coverage_detail {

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

}  // namespace coverage_detail

inline void CoverageGrid::lines(double lo, double hi, double o, int n, int& k0, int& k1) const {
  k0 = std::max(coverage_detail::ceilToInt((lo - o) * inv_cell_ - 0.5), 0);
  k1 = std::min(coverage_detail::floorToInt((hi - o) * inv_cell_ - 0.5), n - 1);
}

inline void CoverageGrid::cellsIn(double a0x, double a0y, double b0x, double b0y, double b1x, double b1y, double a1x,
                                  double a1y, std::vector<std::int32_t>& cells) const {
  const double ymin = std::min(std::min(a0y, b0y), std::min(a1y, b1y));
  const double ymax = std::max(std::max(a0y, b0y), std::max(a1y, b1y));
  int j0, j1;
  lines(ymin, ymax, y0_, ny_, j0, j1);
  if (j1 < j0) return;
  const double xmin = std::min(std::min(a0x, b0x), std::min(a1x, b1x));
  const double xmax = std::max(std::max(a0x, b0x), std::max(a1x, b1x));
  int i0, i1;
  lines(xmin, xmax, x0_, nx_, i0, i1);
  if (i1 < i0) return;
  cellsOnLines(a0x, a0y, b0x, b0y, b1x, b1y, a1x, a1y, j0, j1, i0, i1, cells);
}

inline void CoverageGrid::visit(int c, int vehicle, double t, double revisit_time) {
  CoverageSlot& slot = slots_[c];
  if (slot.last_vehicle == vehicle && t - slot.last_time < revisit_time) {
    slot.last_time = static_cast<float>(t);
    return;
  }
  slot.last_vehicle = static_cast<std::int16_t>(vehicle);
  slot.last_time = static_cast<float>(t);
  std::uint16_t& n = counts_[c];
  if (n == 0) ++covered_;
  if (n == 1) ++overlap_;
  if (n < 0xFFFF) ++n;
  ++visits_;
}

}  // namespace auv
