// What the set-up reports about itself is true (issue 15 side findings): the partition's edge
// cut as METIS counts it, the point cloud's bytes, and PETSc sizes refused where PetscInt would
// wrap.
#include "icepd/domain/discretization.hpp"
#include "icepd/domain/domain.hpp"
#include "icepd/domain/partition.hpp"
#include "scenes.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <numeric>
#include <set>
#include <string>
#include <utility>
#include <vector>

using namespace icepd;

TEST(PartitionStats, EdgeCutCountsEachCutBondOnce) {
  const Scene scene =
      parse_scene(test_scenes::pmb_box(0.3, 0.2, 0.06, 0.01, 3.0, 1), "box", {"partition=points"});
  const PointCloud cloud = discretize(scene);
  PartitionStats stats;
  const std::vector<int> owner = partition_for_parts(scene, cloud, 3, &stats);
  std::vector<long> all(static_cast<std::size_t>(cloud.size));
  std::iota(all.begin(), all.end(), 0L);
  const Families fam = build_families(scene, cloud, all);
  long cut = 0, bonds = 0;
  for (long i = 0; i < cloud.size; ++i)
    for (long b = fam.offsets[i]; b < fam.offsets[i + 1]; ++b) {
      const long j = fam.neighbors[b];
      if (j <= i) continue; // each bond once
      ++bonds;
      cut += owner[i] != owner[j] ? 1 : 0;
    }
  ASSERT_GT(cut, 0);
  EXPECT_LT(cut, bonds);
  EXPECT_EQ(stats.edge_cut, cut);
}

TEST(PartitionStats, CellGraphEdgeCutCountsEachCutAdjacencyOnce) {
  const Scene scene =
      parse_scene(test_scenes::pmb_box(0.6, 0.3, 0.06, 0.01, 3.0, 1), "box", {"partition=cells"});
  const PointCloud cloud = discretize(scene);
  PartitionStats stats;
  const std::vector<int> owner = partition_for_parts(scene, cloud, 4, &stats);
  ASSERT_EQ(stats.method, PartitionMethod::Cells);
  // The cells of the partition (size delta from the points' minimum), each with its part.
  const double cell = scene.horizon();
  double lo[3], hi[3];
  for (int a = 0; a < 3; ++a) lo[a] = hi[a] = cloud.x(0)[a];
  for (long p = 0; p < cloud.size; ++p)
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], cloud.x(p)[a]);
      hi[a] = std::max(hi[a], cloud.x(p)[a]);
    }
  std::map<std::array<long, 3>, int> part_of;
  for (long p = 0; p < cloud.size; ++p) {
    std::array<long, 3> c{};
    for (int a = 0; a < 3; ++a)
      c[a] = std::min(static_cast<long>(std::floor((hi[a] - lo[a]) / cell)),
                      static_cast<long>(std::floor((cloud.x(p)[a] - lo[a]) / cell)));
    const auto [it, inserted] = part_of.emplace(c, owner[p]);
    ASSERT_EQ(it->second, owner[p]) << "a cell split between parts";
  }
  long cut = 0;
  for (const auto& [c, part] : part_of)
    for (long dk = -1; dk <= 1; ++dk)
      for (long dj = -1; dj <= 1; ++dj)
        for (long di = -1; di <= 1; ++di) {
          const std::array<long, 3> d{c[0] + di, c[1] + dj, c[2] + dk};
          const auto other = part_of.find(d);
          if (d > c && other != part_of.end() && other->second != part) ++cut; // each pair once
        }
  ASSERT_GT(cut, 0);
  EXPECT_EQ(stats.edge_cut, cut);
}

TEST(PointCloudBytes, AllocatedOnceAtExactSize) {
  // A box and a cylinder (whose sites are counted by the same loop that places them).
  const Scene scene = parse_scene("name: cloud\nlattice: {spacing: 0.01}\n"
                                  "materials:\n  ice: {model: pmb, density: 900, youngs_modulus: "
                                  "1.2e8}\n"
                                  "bodies:\n"
                                  "  - {name: ice, material: ice, shape: {type: box, min: [0, 0, "
                                  "0], max: [0.5, 0.3, 0.06]}}\n"
                                  "  - {name: pile, rigid: true, shape: {type: cylinder, base: "
                                  "[-0.03, 0.15, -0.01], axis: z, radius: 0.025, length: 0.08}}\n"
                                  "time: {dt: 1e-6, steps: 1}\n",
                                  "cloud");
  const PointCloud cloud = discretize(scene);
  ASSERT_EQ(cloud.size, 50 * 30 * 6 + 21 * 8);
  const auto n = static_cast<std::size_t>(cloud.size);
  EXPECT_EQ(cloud.position.capacity(), 3 * n);
  EXPECT_EQ(cloud.body.capacity(), n);
  EXPECT_EQ(cloud.volume.capacity(), n);
  // What `icepd check` reports per rank: 24 + 4 + 8 B a point and the per-body entries.
  EXPECT_EQ(cloud.bytes(), 36.0 * static_cast<double>(n) + 3 * sizeof(long) + 2 * 48);
}

TEST(PetscSize, RefusedWithTheNumbersWherePetscIntWouldWrap) {
  EXPECT_EQ(petsc_size(1000, 6, "X"), 6000);
  EXPECT_EQ(petsc_size(0, 6, "X"), 0);
  const long max = static_cast<long>(std::numeric_limits<PetscInt>::max());
  EXPECT_EQ(petsc_size(max, 1, "X"), static_cast<PetscInt>(max));
  const long too_many = max / 6 + 1; // 357,913,942 points with a 32-bit PetscInt
  try {
    petsc_size(too_many, 6, "the state vector");
    FAIL() << "6 x " << too_many << " fits no PetscInt of " << sizeof(PetscInt) << " bytes";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("the state vector needs 6 x " + std::to_string(too_many)),
              std::string::npos)
        << what;
    EXPECT_NE(what.find(std::to_string(max)), std::string::npos) << what;
  }
  EXPECT_THROW(petsc_size(-1, 6, "X"), InputError);
}
