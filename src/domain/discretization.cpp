#include "icepd/domain/discretization.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <string>

namespace icepd {

namespace {

long cells_along(double length, double dx) {
  return std::max(1L, std::lround(length / dx));
}

// The lattice sites of a box or a cylinder, in scene-id order: appended to *out, or only counted
// when out is null (the same loops, so the count is exact and the cloud is allocated once).
long add_box(const Shape& s, double dx, std::vector<double>* out) {
  long n[3];
  for (int a = 0; a < 3; ++a) n[a] = cells_along(s.max[a] - s.min[a], dx);
  if (out == nullptr) return n[0] * n[1] * n[2];
  for (long k = 0; k < n[2]; ++k)
    for (long j = 0; j < n[1]; ++j)
      for (long i = 0; i < n[0]; ++i) {
        out->push_back(s.min[0] + (static_cast<double>(i) + 0.5) * dx);
        out->push_back(s.min[1] + (static_cast<double>(j) + 0.5) * dx);
        out->push_back(s.min[2] + (static_cast<double>(k) + 0.5) * dx);
      }
  return n[0] * n[1] * n[2];
}

long add_cylinder(const Shape& s, double dx, std::vector<double>* out) {
  const int ax = s.axis, a1 = (ax + 1) % 3, a2 = (ax + 2) % 3;
  const long n_side = cells_along(2.0 * s.radius, dx);
  const long n_axis = cells_along(s.length, dx);
  const double half = 0.5 * static_cast<double>(n_side) * dx;
  const double r2 = s.radius * s.radius * (1.0 + 1e-9);
  long sites = 0;
  for (long k = 0; k < n_axis; ++k)
    for (long j = 0; j < n_side; ++j)
      for (long i = 0; i < n_side; ++i) {
        const double d1 = -half + (static_cast<double>(i) + 0.5) * dx;
        const double d2 = -half + (static_cast<double>(j) + 0.5) * dx;
        if (d1 * d1 + d2 * d2 > r2) continue;
        ++sites;
        if (out == nullptr) continue;
        double p[3];
        p[ax] = s.base[ax] + (static_cast<double>(k) + 0.5) * dx;
        p[a1] = s.base[a1] + d1;
        p[a2] = s.base[a2] + d2;
        out->insert(out->end(), p, p + 3);
      }
  return sites;
}

long add_sites(const Shape& s, double dx, std::vector<double>* out) {
  return s.kind == ShapeKind::Box ? add_box(s, dx, out) : add_cylinder(s, dx, out);
}

// Inside the shape, with the tolerance of the lattice's own radius test for cylinders.
bool inside(const Shape& s, const double* p) {
  if (s.kind == ShapeKind::Box) {
    for (int a = 0; a < 3; ++a)
      if (!(p[a] >= s.min[a] && p[a] <= s.max[a])) return false;
    return true;
  }
  const int ax = s.axis, a1 = (ax + 1) % 3, a2 = (ax + 2) % 3;
  const double along = p[ax] - s.base[ax];
  const double d1 = p[a1] - s.base[a1], d2 = p[a2] - s.base[a2];
  return along >= 0.0 && along <= s.length &&
         d1 * d1 + d2 * d2 <= s.radius * s.radius * (1.0 + 1e-9);
}

// SplitMix64's output function (Steele, Lea & Flood 2014): a bijection of 64-bit words whose
// output bits each depend on every input bit.
std::uint64_t mix64(std::uint64_t z) {
  z += 0x9e3779b97f4a7c15ULL;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

// Moves the points [first, first + count) of a body off their sites (see discretize).
void jitter_body(const Scene& scene, const Shape& shape, long first, long count,
                 std::vector<double>& position) {
  for (long k = 0; k < count; ++k) {
    const long id = first + k;
    double* p = &position[3 * static_cast<std::size_t>(id)];
    const double site[3] = {p[0], p[1], p[2]};
    for (int attempt = 0; attempt < kJitterAttempts; ++attempt) {
      const Vec3 q = jittered_site(scene, site, id, attempt);
      if (inside(shape, q.data())) {
        p[0] = q[0], p[1] = q[1], p[2] = q[2];
        break;
      }
    }
  }
}

} // namespace

double jitter_unit(long seed, long id, long stream) {
  const std::uint64_t h =
      mix64(mix64(mix64(static_cast<std::uint64_t>(seed)) + static_cast<std::uint64_t>(id)) +
            static_cast<std::uint64_t>(stream));
  return static_cast<double>(h >> 11) * 0x1.0p-53;
}

Vec3 jittered_site(const Scene& scene, const double* site, long id, int attempt) {
  const double scale = scene.jitter * scene.spacing;
  Vec3 q{};
  for (int a = 0; a < 3; ++a)
    q[a] = std::fma(jitter_unit(scene.jitter_seed, id, 3L * attempt + a) - 0.5, scale, site[a]);
  return q;
}

LatticeEstimate estimate_lattice(const Scene& scene) {
  LatticeEstimate e;
  const double dx = scene.spacing;
  const auto along = [&](std::size_t b, double length) {
    const double n = std::max(1.0, std::round(length / dx));
    // lround of a count beyond a long is undefined: the discretization would build garbage.
    if (!std::isfinite(n) || n > 9.0e18)
      scene.fail("bodies." + std::to_string(b) + ".shape",
                 "expected a shape whose lattice fits: " + std::to_string(length) +
                     " m at spacing " + std::to_string(dx) + " m is " + std::to_string(n) +
                     " points along one axis");
    return n;
  };
  for (std::size_t b = 0; b < scene.bodies.size(); ++b) {
    const Shape& s = scene.bodies[b].shape;
    double n = 1.0;
    if (s.kind == ShapeKind::Box) {
      for (int a = 0; a < 3; ++a) n *= along(b, s.max[a] - s.min[a]);
    } else {
      const double side = along(b, 2.0 * s.radius);
      n = side * side * along(b, s.length);
    }
    e.per_body.push_back(n);
    e.points += n;
  }
  const double ratio = scene.horizon() / dx;
  e.family = 4.0 / 3.0 * 3.14159265358979323846 * ratio * ratio * ratio;
  return e;
}

PointCloud discretize(const Scene& scene) {
  PointCloud cloud;
  const double dx = scene.spacing;
  const double volume = dx * dx * dx;
  // Counted first: every array is allocated once at its exact size (no growth, no spare
  // capacity; the cloud is held by every rank).
  long total = 0;
  for (const Body& body : scene.bodies) total += add_sites(body.shape, dx, nullptr);
  const auto n = static_cast<std::size_t>(total);
  cloud.position.reserve(3 * n);
  cloud.body.reserve(n);
  cloud.volume.reserve(n);
  cloud.body_first.reserve(scene.bodies.size() + 1);
  cloud.lattice_box.reserve(scene.bodies.size());
  cloud.body_first.push_back(0);
  for (std::size_t b = 0; b < scene.bodies.size(); ++b) {
    const Body& body = scene.bodies[b];
    const std::size_t before = cloud.position.size();
    add_sites(body.shape, dx, &cloud.position);
    const long added = static_cast<long>((cloud.position.size() - before) / 3);
    if (added == 0)
      scene.fail("bodies." + std::to_string(b) + ".shape",
                 "expected a shape that holds at least one lattice point at spacing " +
                     std::to_string(dx) + " m, found none");
    std::array<double, 6> box{};
    for (int a = 0; a < 3; ++a) {
      box[2 * a] = cloud.position[before + a];
      box[2 * a + 1] = cloud.position[before + a];
    }
    for (std::size_t i = before; i < cloud.position.size(); i += 3)
      for (int a = 0; a < 3; ++a) {
        box[2 * a] = std::min(box[2 * a], cloud.position[i + a]);
        box[2 * a + 1] = std::max(box[2 * a + 1], cloud.position[i + a]);
      }
    cloud.lattice_box.push_back(box);
    if (scene.jitter > 0.0) jitter_body(scene, body.shape, cloud.size, added, cloud.position);
    cloud.body.insert(cloud.body.end(), static_cast<std::size_t>(added), static_cast<int>(b));
    cloud.volume.insert(cloud.volume.end(), static_cast<std::size_t>(added), volume);
    cloud.size += added;
    cloud.body_first.push_back(cloud.size);
  }
  return cloud;
}

CellGrid::CellGrid(const double* positions, long count, double cell) {
  if (count > std::numeric_limits<std::int32_t>::max())
    throw std::length_error("cell list: " + std::to_string(count) +
                            " points, more than a 32-bit point id holds");
  double lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};
  for (int a = 0; a < 3; ++a) {
    lo[a] = count > 0 ? positions[a] : 0.0;
    hi[a] = lo[a];
  }
  for (long p = 0; p < count; ++p)
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], positions[3 * p + a]);
      hi[a] = std::max(hi[a], positions[3 * p + a]);
    }
  inv_cell_ = 1.0 / cell;
  // The bounding box only sizes the keys; no array has one entry per box cell.
  double box_cells = 1.0;
  for (int a = 0; a < 3; ++a) {
    origin_[a] = lo[a];
    const double n = std::floor((hi[a] - lo[a]) * inv_cell_) + 1.0;
    box_cells *= n;
    if (!(box_cells <= 0x1p62))
      throw std::length_error("cell list: the points span " + std::to_string(hi[a] - lo[a]) +
                              " m along axis " + std::to_string(a) + ", with cells of " +
                              std::to_string(cell) + " m more than 2^62 cells in all");
    dims_[a] = static_cast<std::int64_t>(n);
  }
  struct Keyed {
    std::uint64_t key;
    std::int32_t id;
  };
  std::vector<Keyed> keyed(static_cast<std::size_t>(count));
  for (long p = 0; p < count; ++p) {
    const double* x = positions + 3 * p;
    keyed[static_cast<std::size_t>(p)] = {key_of(coord(x[0], 0), coord(x[1], 1), coord(x[2], 2)),
                                          static_cast<std::int32_t>(p)};
  }
  // By cell, ids ascending within a cell (the order the dense grid had).
  std::sort(keyed.begin(), keyed.end(), [](const Keyed& a, const Keyed& b) {
    return a.key != b.key ? a.key < b.key : a.id < b.id;
  });
  std::size_t cells = 0;
  for (std::size_t q = 0; q < keyed.size(); ++q)
    cells += q == 0 || keyed[q].key != keyed[q - 1].key;
  cell_key_.reserve(cells);
  start_.reserve(cells + 1);
  ids_.resize(keyed.size());
  for (std::size_t q = 0; q < keyed.size(); ++q) {
    if (q == 0 || keyed[q].key != keyed[q - 1].key) {
      cell_key_.push_back(keyed[q].key);
      start_.push_back(static_cast<std::int64_t>(q));
    }
    ids_[q] = keyed[q].id;
  }
  start_.push_back(static_cast<std::int64_t>(keyed.size()));
}

// The tolerance is far above the rounding of lattice positions and far below the gap to any other
// lattice distance.
double family_reach2(const Scene& scene) {
  const double delta = scene.horizon();
  return delta * delta * (scene.family == FamilyRule::Inclusive ? 1.0 + 1e-9 : 1.0 - 1e-9);
}

Families build_families(const Scene& scene, const PointCloud& cloud,
                        const std::vector<long>& rows) {
  const double delta = scene.horizon();
  const double reach2 = family_reach2(scene);
  const CellGrid grid = [&] {
    try {
      return CellGrid(cloud.position.data(), cloud.size, delta * (1.0 + 1e-8));
    } catch (const std::length_error& e) {
      scene.fail("bodies",
                 std::string("expected bodies a cell list of the horizon can hold: ") + e.what());
    }
  }();
  // Rows grouped by cell: the candidates around a cell are gathered, sorted by scene id and laid
  // out as plain arrays once for all the rows in it, so each family comes out sorted and the
  // distance tests run over contiguous memory.
  const auto cells = static_cast<std::size_t>(grid.cell_count());
  const std::size_t n_rows = rows.size();
  std::vector<std::int64_t> group_first(cells + 1, 0);
  std::vector<std::int32_t> by_cell(n_rows); // row indices k, grouped by cell
  {
    std::vector<std::int32_t> row_cell(n_rows);
    for (std::size_t k = 0; k < n_rows; ++k) {
      row_cell[k] = static_cast<std::int32_t>(grid.cell_of(cloud.x(rows[k]))); // in the grid
      ++group_first[static_cast<std::size_t>(row_cell[k]) + 1];
    }
    std::partial_sum(group_first.begin(), group_first.end(), group_first.begin());
    std::vector<std::int64_t> next(group_first.begin(), group_first.end() - 1);
    for (std::size_t k = 0; k < n_rows; ++k)
      by_cell[static_cast<std::size_t>(next[static_cast<std::size_t>(row_cell[k])]++)] =
          static_cast<std::int32_t>(k);
  }
  Families fam;
  fam.offsets.assign(n_rows + 1, 0);
  std::vector<std::int32_t> cand_id, picked;
  std::vector<double> cand_x, cand_y, cand_z;
  std::vector<int> cand_body;
  // Pass 1 counts each family, pass 2 fills it at its offset: the same test, bit for bit (explicit
  // FMAs, so no contraction the compiler picks per loop can make the passes disagree).
  const auto pass = [&](bool fill) {
    for (std::size_t c = 0; c < cells; ++c) {
      if (group_first[c] == group_first[c + 1]) continue;
      cand_id.clear();
      grid.for_each_near_cell(static_cast<long>(c), 1,
                              [&](std::int32_t q) { cand_id.push_back(q); });
      std::sort(cand_id.begin(), cand_id.end());
      const std::size_t m = cand_id.size();
      cand_x.resize(m), cand_y.resize(m), cand_z.resize(m), cand_body.resize(m);
      for (std::size_t q = 0; q < m; ++q) {
        const double* xq = cloud.x(cand_id[q]);
        cand_x[q] = xq[0], cand_y[q] = xq[1], cand_z[q] = xq[2];
        cand_body[q] = cloud.body[static_cast<std::size_t>(cand_id[q])];
      }
      picked.resize(m + 1);
      for (std::int64_t g = group_first[c]; g < group_first[c + 1]; ++g) {
        const auto k = static_cast<std::size_t>(by_cell[static_cast<std::size_t>(g)]);
        const long id = rows[k];
        const int b = cloud.body[static_cast<std::size_t>(id)];
        if (scene.bodies[static_cast<std::size_t>(b)].rigid) continue;
        const double x0 = cloud.x(id)[0], x1 = cloud.x(id)[1], x2 = cloud.x(id)[2];
        // Branch-free: *out is always written, out advances when the pair is a bond.
        std::int32_t* out = picked.data();
        long count = 0;
        for (std::size_t q = 0; q < m; ++q) {
          const double d0 = cand_x[q] - x0, d1 = cand_y[q] - x1, d2 = cand_z[q] - x2;
          const bool bond = (std::fma(d2, d2, std::fma(d0, d0, d1 * d1)) <= reach2) &
                            (cand_body[q] == b) & (cand_id[q] != id);
          if (fill) {
            *out = cand_id[q];
            out += bond;
          } else {
            count += bond;
          }
        }
        if (!fill) {
          fam.offsets[k + 1] = count;
          continue;
        }
        if (out - picked.data() != fam.size(static_cast<long>(k)))
          throw std::logic_error("build_families: the fill pass found another family size");
        std::copy(picked.data(), out, fam.neighbors.begin() + fam.offsets[k]);
      }
    }
  };
  pass(false);
  std::partial_sum(fam.offsets.begin(), fam.offsets.end(), fam.offsets.begin());
  fam.neighbors.resize(static_cast<std::size_t>(fam.offsets.back()));
  pass(true);
  return fam;
}

} // namespace icepd
