#include "icepd/models/correspondence/failure.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace icepd::corr {

// Cells of side h >= every bond of the rows (x (1 + 1e-9): cell indices of a bond's ends then
// differ by at most 1 per axis). Checked on every bond: any bond that spans more (or too many
// cells for the points) switches screening off, so the skip never rests on an unchecked claim.
EquivalentStrainScreen::EquivalentStrainScreen(const Domain& d, Rows rows) : n_local_(d.n_local()) {
  const long nl = n_local_;
  double longest = 0.0;
  for (std::size_t r = 0; r < rows.count; ++r) {
    const std::int32_t i = rows.index[r];
    for (long b = d.bond_offset[i]; b < d.bond_offset[i + 1]; ++b)
      longest = std::max(longest, d.bond_length(b));
  }
  if (nl == 0 || !(longest > 0.0)) return;
  const double h = longest * (1.0 + 1e-9);
  double lo[3], hi[3];
  for (int a = 0; a < 3; ++a) lo[a] = hi[a] = d.x[static_cast<std::size_t>(a)];
  for (long k = 0; k < nl; ++k)
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], d.x[3 * k + a]);
      hi[a] = std::max(hi[a], d.x[3 * k + a]);
    }
  double total = 1.0;
  for (int a = 0; a < 3; ++a) {
    const double span = std::floor((hi[a] - lo[a]) / h) + 1.0;
    total *= span;
    cells_[a] = span < 1e9 ? static_cast<int>(span) : 0;
  }
  if (!(total <= 4.0 * static_cast<double>(nl) + 1024.0)) return; // sparse points: no grid
  std::vector<std::int32_t> cell_of(static_cast<std::size_t>(nl));
  std::vector<int> coord(static_cast<std::size_t>(3 * nl));
  for (long k = 0; k < nl; ++k) {
    for (int a = 0; a < 3; ++a)
      coord[3 * k + a] = std::min(cells_[a] - 1, static_cast<int>((d.x[3 * k + a] - lo[a]) / h));
    cell_of[k] = (coord[3 * k + 2] * cells_[1] + coord[3 * k + 1]) * cells_[0] + coord[3 * k];
  }
  for (std::size_t r = 0; r < rows.count; ++r) {
    const std::int32_t i = rows.index[r];
    for (long b = d.bond_offset[i]; b < d.bond_offset[i + 1]; ++b) {
      const std::int32_t j = d.bond_neighbor[b];
      for (int a = 0; a < 3; ++a)
        if (std::abs(coord[3 * i + a] - coord[3 * j + a]) > 1) return;
    }
  }
  cell_of_ = std::move(cell_of);
  point_bound_.assign(static_cast<std::size_t>(nl), 0.0);
  cell_max_.assign(static_cast<std::size_t>(total), 0.0);
  around_max_.assign(static_cast<std::size_t>(total), 0.0);
}

// E_b = (E_i + E_n)/2 (a + b == b + a in IEEE, so both ends decide identically), E_eq^2 = 3/2
// E_b':E_b'.
//
// Screening: E -> sqrt(3/2 E':E') is a seminorm, so E_eq(bond) <= (E_eq,i + E_eq,n)/2 (triangle
// inequality). A family whose E_eq,i plus the largest E_eq of any point within one cell of i
// stays below 2 E_cr cannot break, and is skipped. The bound of each point carries a margin for
// rounding: the computed bond value differs from the exact one by a few ulps of the strain's
// largest component M (the deviator subtracts the mean), so bound = E_eq (1 + tau) + tau M with
// tau = 1e-12, about 10^4 times the rounding error of these ~20 operations, and the skip test
// has the same relative margin against 2 E_cr. NaN strains give a NaN bound: never skipped.
long EquivalentStrainScreen::test(Rows rows, const BondView& bonds, const double* strain,
                                  double critical, bool screen, Breaks breaks) {
  const long* offset = bonds.offset;
  const std::int32_t* neighbor = bonds.neighbor;
  const std::uint8_t* intact = bonds.intact;
  const double limit = critical * critical;

  constexpr double tau = 1e-12;
  screen = screen && active();
  const double skip_below = 2.0 * critical * (1.0 - tau);
  if (screen) {
    double* bound = point_bound_.data();
    double* cmax = cell_max_.data();
    std::fill(cell_max_.begin(), cell_max_.end(), 0.0);
    for (long k = 0; k < n_local_; ++k) {
      const double* a = strain + 6 * k;
      const double mean = (a[0] + a[1] + a[2]) / 3.0;
      const double d0 = a[0] - mean, d1 = a[1] - mean, d2 = a[2] - mean;
      const double eq = std::sqrt(
          1.5 * (d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * (a[3] * a[3] + a[4] * a[4] + a[5] * a[5])));
      double m = 0.0;
      for (int c = 0; c < 6; ++c) m = std::max(m, std::abs(a[c]));
      double bk = eq * (1.0 + tau) + tau * m + 1e-300; // 1e-300: denormal strains
      if (!(bk <= std::numeric_limits<double>::max())) bk = std::numeric_limits<double>::infinity();
      bound[k] = bk;
      cmax[cell_of_[k]] = std::max(cmax[cell_of_[k]], bk);
    }
    const int nx = cells_[0], ny = cells_[1], nz = cells_[2];
    for (int cz = 0; cz < nz; ++cz)
      for (int cy = 0; cy < ny; ++cy)
        for (int cx = 0; cx < nx; ++cx) {
          double best = 0.0;
          for (int z = std::max(cz - 1, 0); z <= std::min(cz + 1, nz - 1); ++z)
            for (int y = std::max(cy - 1, 0); y <= std::min(cy + 1, ny - 1); ++y)
              for (int x = std::max(cx - 1, 0); x <= std::min(cx + 1, nx - 1); ++x)
                best = std::max(best, cmax[(z * ny + y) * nx + x]);
          around_max_[(cz * ny + cy) * nx + cx] = best;
        }
  }

  long screened = 0;
  for (std::size_t r = 0; r < rows.count; ++r) {
    const std::int32_t i = rows.index[r];
    if (screen && point_bound_[i] + around_max_[cell_of_[i]] < skip_below) {
      ++screened;
      continue;
    }
    const double* ei = strain + 6 * i;
    for (long b = offset[i]; b < offset[i + 1]; ++b) {
      if (!intact[b]) continue;
      const double* en = strain + 6 * static_cast<long>(neighbor[b]);
      const double a0 = 0.5 * (ei[0] + en[0]), a1 = 0.5 * (ei[1] + en[1]),
                   a2 = 0.5 * (ei[2] + en[2]);
      const double a3 = 0.5 * (ei[3] + en[3]), a4 = 0.5 * (ei[4] + en[4]),
                   a5 = 0.5 * (ei[5] + en[5]);
      const double mean = (a0 + a1 + a2) / 3.0;
      const double d0 = a0 - mean, d1 = a1 - mean, d2 = a2 - mean;
      const double eq2 = 1.5 * (d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * (a3 * a3 + a4 * a4 + a5 * a5));
      if (eq2 > limit) {
        breaks.bonds->push_back(b);
        breaks.lost[i] = 1;
      }
    }
  }
  return screened;
}

double EquivalentStrainScreen::memory_bytes() const {
  return 8.0 * static_cast<double>(point_bound_.size() + cell_max_.size() + around_max_.size()) +
         4.0 * static_cast<double>(cell_of_.size());
}

} // namespace icepd::corr
