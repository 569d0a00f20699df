// The cell list (CellGrid) stores only occupied cells: two bodies far apart or a sparse scene
// cost O(points), not O(bounding-box cells) (issue 18 item 4, issue 15). Checked against counts
// and searches over all pairs computed here.
#include "icepd/domain/discretization.hpp"
#include "icepd/domain/domain.hpp"
#include "icepd/domain/partition.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>
#include <random>
#include <set>
#include <string>
#include <vector>

using namespace icepd;

namespace {

// Two PMB cubes of 6 x 6 x 6 points (dx = 10 mm, delta = 3 dx), the second 1e4 m away along
// every axis: a dense grid of horizon cells over their joint box would have (1e4 / 0.03)^3 =
// 3.7e16 cells.
std::string far_apart_scene(const std::string& extra = "") {
  return "name: far\n"
         "lattice: {spacing: 0.01, horizon_factor: 3" +
         extra +
         "}\n"
         "materials:\n"
         "  ice: {model: pmb, density: 900, youngs_modulus: 1.2e8}\n"
         "bodies:\n"
         "  - {name: near, material: ice, shape: {type: box, min: [0, 0, 0], max: [0.06, 0.06, "
         "0.06]}}\n"
         "  - {name: far, material: ice, shape: {type: box, min: [1e4, 1e4, 1e4], max: [10000.06, "
         "10000.06, 10000.06]}}\n"
         "time: {dt: 1e-6, steps: 1}\n";
}

// Distinct cells of size `cell` (from the points' minimum corner) that hold a point.
std::size_t occupied_cells(const PointCloud& cloud, double cell) {
  double lo[3];
  for (int a = 0; a < 3; ++a) lo[a] = cloud.x(0)[a];
  for (long p = 0; p < cloud.size; ++p)
    for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], cloud.x(p)[a]);
  std::set<std::array<long, 3>> cells;
  for (long p = 0; p < cloud.size; ++p) {
    std::array<long, 3> c{};
    for (int a = 0; a < 3; ++a)
      c[a] = static_cast<long>(std::floor((cloud.x(p)[a] - lo[a]) * (1.0 / cell)));
    cells.insert(c);
  }
  return cells.size();
}

// Families by a test of all pairs (the rule of build_families: same deformable body,
// |xi|^2 <= family_reach2).
void expect_brute_force_families(const Scene& scene, const PointCloud& cloud, const Families& fam) {
  const double reach2 = family_reach2(scene);
  ASSERT_EQ(fam.rows(), cloud.size);
  long bonds = 0;
  for (long i = 0; i < cloud.size; ++i) {
    std::vector<long> expect;
    if (!scene.bodies[cloud.body[i]].rigid)
      for (long j = 0; j < cloud.size; ++j) {
        if (j == i || cloud.body[j] != cloud.body[i]) continue;
        const double d0 = cloud.x(j)[0] - cloud.x(i)[0], d1 = cloud.x(j)[1] - cloud.x(i)[1],
                     d2 = cloud.x(j)[2] - cloud.x(i)[2];
        if (d0 * d0 + d1 * d1 + d2 * d2 <= reach2) expect.push_back(j);
      }
    const std::vector<long> got(fam.neighbors.begin() + fam.offsets[i],
                                fam.neighbors.begin() + fam.offsets[i + 1]);
    ASSERT_EQ(got, expect) << "point " << i;
    bonds += static_cast<long>(got.size());
  }
  EXPECT_GT(bonds, 0);
}

} // namespace

TEST(CellGrid, FarApartBodiesStoreOnlyOccupiedCells) {
  for (const std::string jitter : {"", ", jitter: 0.6"}) {
    const Scene scene = parse_scene(far_apart_scene(jitter), "far");
    const PointCloud cloud = discretize(scene);
    ASSERT_EQ(cloud.size, 2 * 216);
    const double cell = scene.horizon() * (1.0 + 1e-8);
    const CellGrid grid(cloud.position.data(), cloud.size, cell);
    // 2 x 2 x 2 cells per cube without jitter; the cell count is the occupied count, nowhere
    // near the 3.7e16 cells of the joint bounding box.
    EXPECT_EQ(static_cast<std::size_t>(grid.cell_count()), occupied_cells(cloud, cell)) << jitter;
    EXPECT_LE(grid.cell_count(), cloud.size);
    if (jitter.empty()) EXPECT_EQ(grid.cell_count(), 16);

    std::vector<long> rows(static_cast<std::size_t>(cloud.size));
    std::iota(rows.begin(), rows.end(), 0L);
    expect_brute_force_families(scene, cloud, build_families(scene, cloud, rows));

    // The whole set-up of one rank, and both partition graphs, hold only occupied cells too.
    const std::vector<int> owner(static_cast<std::size_t>(cloud.size), 0);
    const Domain d(MPI_COMM_SELF, scene, cloud, owner, {});
    EXPECT_EQ(d.n_owned, cloud.size);
    for (const char* method : {"points", "cells"}) {
      const Scene split =
          parse_scene(far_apart_scene(jitter), "far", {std::string("partition=") + method});
      PartitionStats stats;
      const std::vector<int> parts = partition_for_parts(split, cloud, 2, &stats);
      ASSERT_EQ(parts.size(), static_cast<std::size_t>(cloud.size));
      ASSERT_EQ(stats.points_per_rank.size(), 2u);
      EXPECT_GT(stats.points_per_rank[0], 0) << method;
      EXPECT_GT(stats.points_per_rank[1], 0) << method;
    }
  }
}

TEST(CellGrid, VisitsEveryPointWithinOneCellOnceFromAnywhere) {
  // A sparse random cloud (clusters far apart) and query points inside, at the edges and far
  // outside its box: every point within one cell size of the query is visited exactly once.
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::vector<double> x;
  for (int cluster = 0; cluster < 4; ++cluster) {
    const double shift = 1e3 * cluster * cluster;
    for (int p = 0; p < 300; ++p)
      for (int a = 0; a < 3; ++a) x.push_back(shift * (a == cluster % 3 ? 1.0 : 0.5) + unit(rng));
  }
  const long n = static_cast<long>(x.size() / 3);
  const double cell = 0.25;
  const CellGrid grid(x.data(), n, cell);
  EXPECT_LE(grid.cell_count(), n);
  EXPECT_GT(grid.cell_count(), 4 * 64 / 2); // the clusters' 4^3 cells each, most occupied
  std::vector<std::array<double, 3>> queries;
  for (long p = 0; p < n; p += 7) queries.push_back({x[3 * p], x[3 * p + 1], x[3 * p + 2]});
  for (int q = 0; q < 200; ++q)
    queries.push_back({-0.3 + 1.6 * unit(rng), -0.3 + 1.6 * unit(rng), 500 * unit(rng) - 0.2});
  queries.push_back({-1e300, 0.5, 0.5});
  queries.push_back({1e300, 1e300, -1e300});
  for (const auto& y : queries) {
    std::vector<long> seen;
    grid.for_each_near(y.data(), 1, [&](long id) { seen.push_back(id); });
    std::sort(seen.begin(), seen.end());
    ASSERT_TRUE(std::adjacent_find(seen.begin(), seen.end()) == seen.end()) << "a point twice";
    for (long p = 0; p < n; ++p) {
      const double d0 = x[3 * p] - y[0], d1 = x[3 * p + 1] - y[1], d2 = x[3 * p + 2] - y[2];
      if (d0 * d0 + d1 * d1 + d2 * d2 <= cell * cell)
        ASSERT_TRUE(std::binary_search(seen.begin(), seen.end(), p))
            << "point " << p << " within one cell of (" << y[0] << ", " << y[1] << ", " << y[2]
            << ") not visited";
    }
  }
  const CellGrid empty(nullptr, 0, cell);
  EXPECT_EQ(empty.cell_count(), 0);
  long visits = 0;
  empty.for_each_near(queries[0].data(), 1, [&](long) { ++visits; });
  EXPECT_EQ(visits, 0);
}
