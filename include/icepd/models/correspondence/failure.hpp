// Eq. 9 equivalent-strain failure of the correspondence model with its screen: families that
// provably cannot break this evaluation are skipped (exact: the skip never changes a decision).
#pragma once

#include "icepd/domain/domain.hpp"
#include "icepd/models/correspondence/kernels.hpp"

#include <cstdint>
#include <vector>

namespace icepd::corr {

class EquivalentStrainScreen {
public:
  // Cells of side >= the longest bond of the rows over the local points, so every bond joins the
  // same or adjacent cells. Off (every family tested) when some bond spans more, or the cells
  // would outnumber the points too far (sparse clouds).
  EquivalentStrainScreen(const Domain& d, Rows rows);

  bool active() const { return !cell_of_.empty(); }

  // Eq. 9 on every intact bond of the rows: E_b = (E_i + E_n)/2 breaks when 3/2 E_b':E_b' >
  // critical^2. strain: 6 per local point (ghosts current). Families the screen clears are
  // skipped when `screen` is on. Failing bonds go to breaks in row and bond order. Returns the
  // number of families skipped.
  long test(Rows rows, const BondView& bonds, const double* strain, double critical, bool screen,
            Breaks breaks);

  double memory_bytes() const;

private:
  long n_local_ = 0;
  std::vector<std::int32_t> cell_of_; // per local point; empty: screening off
  int cells_[3] = {0, 0, 0};
  std::vector<double> point_bound_, cell_max_, around_max_;
};

} // namespace icepd::corr
