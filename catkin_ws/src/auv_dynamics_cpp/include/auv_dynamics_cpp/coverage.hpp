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
#pragma once

#include <cstdint>
#include <vector>

#include "auv_dynamics_cpp/scenario.hpp"

namespace auv {

class CoverageGrid {
 public:
  CoverageGrid() = default;
  CoverageGrid(const Area& area, double cell_size);

  void clear();

  // Sweeps the quadrilateral (a0, b0, b1, a1) for vehicle `vehicle` at time t.
  void sweep(int vehicle, double a0x, double a0y, double b0x, double b0y, double b1x, double b1y, double a1x,
             double a1y, double t, double revisit_time);
  // The same in two halves, so that a caller sweeping for several vehicles
  // can first find every cell (appended to `cells`, each prefetched) and
  // then visit them in the same order, the memory accesses overlapping.
  void cellsIn(double a0x, double a0y, double b0x, double b0y, double b1x, double b1y, double a1x, double a1y,
               std::vector<std::int32_t>& cells) const;
  void visit(int cell, int vehicle, double t, double revisit_time);

  int nx() const { return nx_; }
  int ny() const { return ny_; }
  double cellSize() const { return cell_; }
  double xMin() const { return x0_; }
  double yMin() const { return y0_; }
  // Visit counts, row-major.
  std::vector<std::uint16_t> counts() const;
  void copyCounts(std::uint16_t* out) const;
  std::size_t cells() const { return cell_state_.size(); }
  std::size_t coveredCells() const { return covered_; }  // count >= 1
  std::size_t overlapCells() const { return overlap_; }  // count >= 2
  std::uint64_t totalVisits() const { return visits_; }
  // Fraction of the grid's cells visited at least once.
  double coveredFraction() const { return cells() ? double(covered_) / double(cells()) : 0.0; }
  // Fraction of the visited cells visited more than once.
  double overlapFraction() const { return covered_ ? double(overlap_) / double(covered_) : 0.0; }

 private:
  int nx_ = 0, ny_ = 0;
  double cell_ = 1.0, x0_ = 0.0, y0_ = 0.0;
  // A cell's count and who swept it last, and when, in 8 bytes: one memory
  // access per visit (the grids of a large batch do not fit in the caches).
  struct Cell {
    std::uint16_t count = 0;
    std::int16_t last_vehicle = -1;  // scenarios have at most 4096 vehicles
    float last_time = 0.0f;
  };
  std::vector<Cell> cell_state_;
  std::size_t covered_ = 0, overlap_ = 0;
  std::uint64_t visits_ = 0;
};

}  // namespace auv
