// Lattice and family construction checked against counts computed independently here.
#include "icepd/domain/discretization.hpp"
#include "scenes.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numeric>

using namespace icepd;

namespace {

// Neighbours of lattice point (i,j,k) in an nx*ny*nz lattice: integer offsets with
// a^2+b^2+c^2 <= m^2 (m = delta/dx; < m^2 when exclusive), inside the box. No cell list.
long lattice_family_size(long i, long j, long k, long nx, long ny, long nz, double m,
                         bool exclusive = false) {
  const long r = static_cast<long>(std::floor(m));
  const double m2 = exclusive ? m * m - 1e-9 : m * m + 1e-9;
  long count = 0;
  for (long c = -r; c <= r; ++c)
    for (long b = -r; b <= r; ++b)
      for (long a = -r; a <= r; ++a) {
        if (a == 0 && b == 0 && c == 0) continue;
        if (static_cast<double>(a * a + b * b + c * c) > m2) continue;
        if (i + a < 0 || i + a >= nx || j + b < 0 || j + b >= ny || k + c < 0 || k + c >= nz)
          continue;
        ++count;
      }
  return count;
}

} // namespace

TEST(Discretization, PlateFamilySizesMatchLatticeCount) {
  // The paper's plate: 100 x 100 x 6 points, delta = 3 dx.
  const Scene scene = parse_scene(test_scenes::pmb_box(1.0, 1.0, 0.06, 0.01, 3.0, 1), "plate");
  const PointCloud cloud = discretize(scene);
  ASSERT_EQ(cloud.size, 60000);
  std::vector<long> rows(static_cast<std::size_t>(cloud.size));
  std::iota(rows.begin(), rows.end(), 0L);
  const Families fam = build_families(scene, cloud, rows);
  long total = 0;
  for (long id = 0; id < cloud.size; ++id) {
    const long i = id % 100, j = (id / 100) % 100, k = id / 10000;
    // Point ids are lattice order with x fastest: check the position agrees.
    ASSERT_NEAR(cloud.x(id)[0], 0.005 + 0.01 * static_cast<double>(i), 1e-12);
    ASSERT_NEAR(cloud.x(id)[2], 0.005 + 0.01 * static_cast<double>(k), 1e-12);
    const long expected = lattice_family_size(i, j, k, 100, 100, 6, 3.0);
    ASSERT_EQ(fam.size(id), expected) << "point " << id;
    total += expected;
    for (long b = fam.offsets[id] + 1; b < fam.offsets[id + 1]; ++b)
      ASSERT_LT(fam.neighbors[b - 1], fam.neighbors[b]) << "family not sorted by scene id";
  }
  // An interior point of a full lattice has 122 neighbours within 3 dx.
  EXPECT_EQ(lattice_family_size(50, 50, 3, 100, 100, 100, 3.0), 122);
  EXPECT_EQ(static_cast<long>(fam.neighbors.size()), total);
}

TEST(Discretization, ExclusiveFamilyLeavesOutThePointsAtExactlyDelta) {
  // lattice.family: exclusive is the paper's Eq. 4, |xi| < delta: at delta = 3 dx an interior
  // point has 92 neighbours, the 30 at exactly 3 dx ((3,0,0) x 6 and (2,2,1) x 24) left out.
  EXPECT_EQ(lattice_family_size(50, 50, 50, 100, 100, 100, 3.0, true), 92);
  const std::string base = test_scenes::pmb_box(0.11, 0.11, 0.11, 0.01, 3.0, 1);
  const Scene inclusive = parse_scene(base, "box");
  const Scene exclusive = parse_scene(base, "box", {"lattice.family=exclusive"});
  ASSERT_EQ(inclusive.family, FamilyRule::Inclusive); // the default
  ASSERT_EQ(exclusive.family, FamilyRule::Exclusive);
  const PointCloud cloud = discretize(exclusive);
  ASSERT_EQ(cloud.size, 11 * 11 * 11);
  std::vector<long> rows(static_cast<std::size_t>(cloud.size));
  std::iota(rows.begin(), rows.end(), 0L);
  const Families in = build_families(inclusive, cloud, rows);
  const Families ex = build_families(exclusive, cloud, rows);
  for (long id = 0; id < cloud.size; ++id) {
    const long i = id % 11, j = (id / 11) % 11, k = id / 121;
    ASSERT_EQ(in.size(id), lattice_family_size(i, j, k, 11, 11, 11, 3.0)) << "point " << id;
    ASSERT_EQ(ex.size(id), lattice_family_size(i, j, k, 11, 11, 11, 3.0, true)) << "point " << id;
  }
  EXPECT_EQ(in.size(5 + 11 * 5 + 121 * 5), 122); // the centre point
  EXPECT_EQ(ex.size(5 + 11 * 5 + 121 * 5), 92);
}

TEST(Discretization, FamiliesAreSymmetric) {
  const Scene scene = parse_scene(test_scenes::pmb_box(0.1, 0.07, 0.05, 0.01, 3.015, 1), "box");
  const PointCloud cloud = discretize(scene);
  std::vector<long> rows(static_cast<std::size_t>(cloud.size));
  std::iota(rows.begin(), rows.end(), 0L);
  const Families fam = build_families(scene, cloud, rows);
  for (long i = 0; i < cloud.size; ++i)
    for (long b = fam.offsets[i]; b < fam.offsets[i + 1]; ++b) {
      const long j = fam.neighbors[b];
      const auto* begin = fam.neighbors.data() + fam.offsets[j];
      const auto* end = fam.neighbors.data() + fam.offsets[j + 1];
      ASSERT_TRUE(std::binary_search(begin, end, i)) << i << " in family of " << j;
    }
}

TEST(Discretization, CylinderPointsLieInsideRadius) {
  const std::string text = "name: cyl\nlattice: {spacing: 0.01}\n"
                           "bodies:\n  - {name: pile, rigid: true, shape: {type: cylinder, base: "
                           "[0.5, 0.5, -0.01], axis: z, radius: 0.025, length: 0.08}, motion: "
                           "{velocity: [0.1, 0, 0]}}\ntime: {dt: 1e-6, steps: 1}\n";
  const Scene scene = parse_scene(text, "cyl");
  const PointCloud cloud = discretize(scene);
  // 5 x 5 cross-section cells, the 4 corners (distance 0.028 > 0.025) are out: 21 per layer.
  EXPECT_EQ(cloud.size, 21 * 8);
  for (long p = 0; p < cloud.size; ++p) {
    const double dx = cloud.x(p)[0] - 0.5, dy = cloud.x(p)[1] - 0.5;
    EXPECT_LE(std::hypot(dx, dy), 0.025 + 1e-12);
    EXPECT_GT(cloud.x(p)[2], -0.01);
    EXPECT_LT(cloud.x(p)[2], 0.07);
  }
}
