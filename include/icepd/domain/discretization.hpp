// Discretization: bodies -> material points on a simple cubic lattice (optionally jittered),
// and families (bonds) within the horizon found with a cell list. Scene id = index of a point in
// the PointCloud; it is the same on every rank and for every rank count.
#pragma once

#include "icepd/scene/scene.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

namespace icepd {

struct PointCloud {
  long size = 0;
  std::vector<double> position; // 3 * size, reference configuration (m)
  std::vector<int> body;        // body index in Scene::bodies
  std::vector<double> volume;   // m^3 (dx^3)
  std::vector<long> body_first; // points of body b are [body_first[b], body_first[b+1])
  // Per body: min x, max x, min y, max y, min z, max z of its lattice sites (the positions
  // before jitter; equal to the positions' box without it). Edge regions count point layers
  // from it (domain/boundaries.cpp).
  std::vector<std::array<double, 6>> lattice_box;

  const double* x(long id) const { return &position[3 * id]; }
  // Bytes its arrays hold (capacity, what every rank pays): 36 per point (24 position, 4 body,
  // 8 volume), discretize allocating each array once at its exact size.
  double bytes() const {
    return static_cast<double>(position.capacity() * sizeof(double) +
                               body.capacity() * sizeof(int) + volume.capacity() * sizeof(double) +
                               body_first.capacity() * sizeof(long) +
                               lattice_box.capacity() * sizeof(std::array<double, 6>));
  }
};

// Points at the centres of the lattice cells of size dx that fill each shape. Box: round(L/dx)
// cells per side starting at min; cylinder: the cells of its bounding box whose centre lies
// within the radius. Scene ids follow the bodies, then the lattice order (x fastest).
// With lattice.jitter a > 0 each point is then moved off its site to jittered_site(scene, site,
// id, attempt) for attempt = 0, 1, ... until it lies inside its body's shape (rejection; after
// kJitterAttempts misses it stays on its site). Volumes stay dx^3. Throws InputError for a body
// with no points.
PointCloud discretize(const Scene& scene);

// What discretize would build, by arithmetic only (nothing allocated): the lattice points of
// every body (a cylinder counted as its bounding lattice box, an upper bound) and the family
// size of an interior point. Throws InputError naming the body when its lattice counts are
// not finite or do not fit a long (a spacing of 1e-300, extents of 1e300).
struct LatticeEstimate {
  double points = 0.0;          // total over the bodies (may exceed 2^53: then approximate)
  double family = 0.0;          // bonds of an interior point: 4/3 pi (horizon/spacing)^3
  std::vector<double> per_body; // points of each body
};
LatticeEstimate estimate_lattice(const Scene& scene);

// Where point `id` goes at `attempt`: site + (u - 1/2) a dx per axis, as one fused multiply-add
// (so no compiler contraction can round it differently elsewhere), u in [0, 1) from
// jitter_unit(lattice.seed, id, 3 attempt + axis). Each offset lies in [-a dx/2, a dx/2]. A pure
// function of its arguments: no state, so it is the same on every rank, for any rank count and
// in whatever order points are visited.
Vec3 jittered_site(const Scene& scene, const double* site, long id, int attempt);
// The counter-based hash behind it (SplitMix64's output function applied to seed, then + id,
// then + stream): a uniform double in [0, 1) with 53 random bits.
double jitter_unit(long seed, long id, long stream);
inline constexpr int kJitterAttempts = 64;

// Families in CSR: neighbours of rows[k] are neighbors[offsets[k] .. offsets[k+1]), scene ids
// sorted ascending. Bonds join points of the same deformable body with |xi| <= horizon (with a
// relative tolerance of 1e-9 so lattice points at exactly delta are in, independent of rounding).
// Rigid bodies have empty families. Counted, then filled at exact size (no growth, no spare
// capacity); scene ids in 4 bytes (a cloud holds fewer than 2^31 points, see CellGrid).
struct Families {
  std::vector<long> offsets{0};
  std::vector<std::int32_t> neighbors;
  long rows() const { return static_cast<long>(offsets.size()) - 1; }
  long size(long k) const { return offsets[k + 1] - offsets[k]; }
};
Families build_families(const Scene& scene, const PointCloud& cloud, const std::vector<long>& rows);

// The family rule: two points of one body are bonded when |xi|^2 <= family_reach2(scene).
// delta^2 (1 + 1e-9) for lattice.family inclusive, delta^2 (1 - 1e-9) for exclusive, so the
// rounding of lattice positions never decides whether a point at exactly delta is in. A jittered
// cloud has (almost surely) no pair at exactly delta: both rules are then |xi| <= delta up to a
// relative 5e-10, and every pair within it is found (cells of delta, tested against all pairs).
double family_reach2(const Scene& scene);

// Cell list for neighbour and contact search: cubic cells of at least `cell` size, of which only
// the occupied ones are stored (sorted by key), so two bodies far apart or a sparse scene cost
// O(points), not O(bounding-box cells). Ids are indices into `positions`.
class CellGrid {
public:
  // Throws std::length_error when the points span more than 2^62 cells (the key would not fit
  // 64 bits) or count does not fit a 32-bit id.
  CellGrid(const double* positions, long count, double cell);
  // Occupied cells: the only cells the grid stores.
  long cell_count() const { return static_cast<long>(cell_key_.size()); }
  // Calls visit(id) for every point id stored in cells within `reach` cells of point p (a
  // superset of the points within reach * cell of p; callers test the distance).
  template <class F> void for_each_near(const double* p, int reach, F&& visit) const {
    if (cell_key_.empty()) return;
    std::int64_t c[3];
    for (int a = 0; a < 3; ++a) c[a] = coord(p[a], a);
    visit_block(c, reach, visit);
  }
  // The index in [0, cell_count()) of the occupied cell that holds p, or -1 if p's cell holds
  // no point.
  long cell_of(const double* p) const {
    if (cell_key_.empty()) return -1;
    const std::uint64_t key = key_of(coord(p[0], 0), coord(p[1], 1), coord(p[2], 2));
    const auto it = std::lower_bound(cell_key_.begin(), cell_key_.end(), key);
    return it != cell_key_.end() && *it == key ? static_cast<long>(it - cell_key_.begin()) : -1;
  }
  // Calls visit(id) for every point id in the cells within `reach` cells of occupied cell
  // `cell` (0 <= cell < cell_count()): for_each_near of any point of that cell.
  template <class F> void for_each_near_cell(long cell, int reach, F&& visit) const {
    const std::uint64_t key = cell_key_[static_cast<std::size_t>(cell)];
    const auto d0 = static_cast<std::uint64_t>(dims_[0]), d1 = static_cast<std::uint64_t>(dims_[1]);
    const std::int64_t c[3] = {static_cast<std::int64_t>(key % d0),
                               static_cast<std::int64_t>((key / d0) % d1),
                               static_cast<std::int64_t>(key / (d0 * d1))};
    visit_block(c, reach, visit);
  }

private:
  template <class F> void visit_block(const std::int64_t* c, int reach, F& visit) const {
    const auto first = cell_key_.begin(), last = cell_key_.end();
    for (std::int64_t k = c[2] - reach; k <= c[2] + reach; ++k) {
      if (k < 0 || k >= dims_[2]) continue;
      for (std::int64_t j = c[1] - reach; j <= c[1] + reach; ++j) {
        if (j < 0 || j >= dims_[1]) continue;
        // The cells i - reach .. i + reach of row (j, k) have consecutive keys: one search.
        const auto lo = key_of(std::max<std::int64_t>(0, c[0] - reach), j, k);
        const auto hi = key_of(std::min<std::int64_t>(dims_[0] - 1, c[0] + reach), j, k);
        for (auto it = std::lower_bound(first, last, lo); it != last && *it <= hi; ++it) {
          const std::size_t cell = static_cast<std::size_t>(it - first);
          for (std::int64_t q = start_[cell]; q < start_[cell + 1]; ++q) visit(ids_[q]);
        }
      }
    }
  }
  std::uint64_t key_of(std::int64_t i, std::int64_t j, std::int64_t k) const {
    return static_cast<std::uint64_t>((k * dims_[1] + j) * dims_[0] + i);
  }
  std::int64_t coord(double v, int axis) const {
    // Clamped in double first: a query far outside (or NaN) must not overflow the cast.
    double c = std::floor((v - origin_[axis]) * inv_cell_);
    if (!(c > 0.0)) c = 0.0;
    const auto top = static_cast<double>(dims_[axis] - 1);
    return static_cast<std::int64_t>(c < top ? c : top);
  }
  double origin_[3]{}, inv_cell_ = 1.0;
  std::int64_t dims_[3]{1, 1, 1};       // cells of the bounding box per axis (never allocated)
  std::vector<std::uint64_t> cell_key_; // occupied cells, (k dims_1 + j) dims_0 + i, ascending
  std::vector<std::int64_t> start_; // cell_count + 1: ids_ of cell c are [start_[c], start_[c+1])
  std::vector<std::int32_t> ids_;   // point ids by cell, ascending within a cell
};

} // namespace icepd
