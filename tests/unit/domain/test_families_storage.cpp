// How families and bond lengths are stored (issue 15 item 4): families counted then filled at
// exact size with 4-byte ids, and bond lengths in 1-byte classes at any lattice spacing (by
// integer lattice offset once the rounding variants of the exact lengths exceed 256).
#include "icepd/domain/discretization.hpp"
#include "icepd/domain/domain.hpp"
#include "scenes.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>
#include <set>
#include <string>
#include <type_traits>
#include <vector>

using namespace icepd;

namespace {

// A PMB cube of 16^3 points at dx = 3.1 mm with delta = 5 dx, whose coordinates cross the
// powers of two 2, 4 and 8: its exact bond lengths come in 499 rounding variants of 22 lattice
// offsets |(a, b, c)|^2 = a^2 + b^2 + c^2 <= 25 (counted by a separate program over all pairs
// of the lattice; the Domain before issue 15 kept them as one double per bond, 13 B/bond).
std::string variant_rich_cube(int horizon_factor) {
  return "name: variants\n"
         "lattice: {spacing: 0.0031, horizon_factor: " +
         std::to_string(horizon_factor) +
         "}\n"
         "materials:\n"
         "  ice: {model: pmb, density: 900, youngs_modulus: 1.2e8}\n"
         "bodies:\n"
         "  - {name: ice, material: ice, shape: {type: box, min: [1.99, 3.99, 7.99], max: "
         "[2.0396, 4.0396, 8.0396]}}\n"
         "time: {dt: 1e-6, steps: 1}\n";
}

// The exact |x_j - x_i| the Domain computes for the reference positions (same FMA order).
double exact_length(const Domain& d, long i, long j) {
  const double d0 = d.x[3 * j] - d.x[3 * i], d1 = d.x[3 * j + 1] - d.x[3 * i + 1],
               d2 = d.x[3 * j + 2] - d.x[3 * i + 2];
  return std::sqrt(std::fma(d2, d2, std::fma(d0, d0, d1 * d1)));
}

} // namespace

TEST(FamilyStorage, CountedThenFilledAtExactSizeWithFourByteIds) {
  static_assert(std::is_same_v<decltype(Families::neighbors)::value_type, std::int32_t>);
  const Scene scene = parse_scene(test_scenes::pmb_box(0.2, 0.1, 0.06, 0.01, 3.0, 1), "box");
  const PointCloud cloud = discretize(scene);
  std::vector<long> all(static_cast<std::size_t>(cloud.size));
  std::iota(all.begin(), all.end(), 0L);
  const Families fam = build_families(scene, cloud, all);
  ASSERT_GT(fam.neighbors.size(), 0u);
  // No growth by push_back: the array was allocated once, at the counted size.
  EXPECT_EQ(fam.neighbors.capacity(), fam.neighbors.size());
  EXPECT_EQ(fam.offsets.size(), all.size() + 1);
  EXPECT_EQ(fam.offsets.back(), static_cast<long>(fam.neighbors.size()));

  // Rows in any order and any subset (the Domain's owned points in Morton order) get exactly the
  // families of those points: grouping rows by cell must not reorder the output.
  std::vector<long> some(all);
  std::mt19937 rng(3);
  std::shuffle(some.begin(), some.end(), rng);
  some.resize(some.size() / 3);
  const Families part = build_families(scene, cloud, some);
  ASSERT_EQ(part.rows(), static_cast<long>(some.size()));
  EXPECT_EQ(part.neighbors.capacity(), part.neighbors.size());
  for (std::size_t k = 0; k < some.size(); ++k) {
    const long id = some[k];
    ASSERT_EQ(part.size(static_cast<long>(k)), fam.size(id)) << "row " << k << " point " << id;
    ASSERT_TRUE(std::equal(part.neighbors.begin() + part.offsets[k],
                           part.neighbors.begin() + part.offsets[k + 1],
                           fam.neighbors.begin() + fam.offsets[id]))
        << "row " << k << " point " << id;
  }

  // The Domain takes the families' array as its bonds (local indices), no second copy grown.
  const std::vector<int> owner(static_cast<std::size_t>(cloud.size), 0);
  const Domain d(MPI_COMM_SELF, scene, cloud, owner, {});
  EXPECT_EQ(d.n_bonds(), static_cast<long>(fam.neighbors.size()));
  EXPECT_EQ(d.bond_neighbor.capacity(), d.bond_neighbor.size());
}

TEST(BondLengthClasses, ExactDoublesWhileTheyFitInOneByte) {
  // delta = 3 dx: 122 distinct exact lengths, each bond's class gives its own exact double.
  const Scene scene = parse_scene(variant_rich_cube(3), "variants");
  const PointCloud cloud = discretize(scene);
  const std::vector<int> owner(static_cast<std::size_t>(cloud.size), 0);
  const Domain d(MPI_COMM_SELF, scene, cloud, owner, {});
  ASSERT_TRUE(d.bond_lengths_classed());
  EXPECT_GT(d.length_table.size(), 22u); // rounding variants, not only the offsets
  for (long i = 0; i < d.n_owned; ++i)
    for (long b = d.bond_offset[i]; b < d.bond_offset[i + 1]; ++b)
      ASSERT_EQ(d.bond_length(b), exact_length(d, i, d.bond_neighbor[b])) << "bond " << b;
}

TEST(BondLengthClasses, PastTheRoundingVariantsClassedByLatticeOffset) {
  const Scene scene = parse_scene(variant_rich_cube(5), "variants");
  const PointCloud cloud = discretize(scene);
  ASSERT_EQ(cloud.size, 16 * 16 * 16);
  const std::vector<int> owner(static_cast<std::size_t>(cloud.size), 0);
  const Domain d(MPI_COMM_SELF, scene, cloud, owner, {});
  std::set<double> exact;
  std::set<long> offsets;
  const double dx = 0.0031;
  for (long i = 0; i < d.n_owned; ++i)
    for (long b = d.bond_offset[i]; b < d.bond_offset[i + 1]; ++b) {
      const long j = d.bond_neighbor[b];
      const double len = exact_length(d, i, j);
      exact.insert(len);
      long n = 0;
      for (int a = 0; a < 3; ++a) {
        const long s = std::lround((d.x[3 * j + a] - d.x[3 * i + a]) / dx);
        n += s * s;
      }
      offsets.insert(n);
      // The offset's length, which differs from the bond's own exact double only by the
      // rounding of the positions (coordinates below 8.1: 2 x 8.1 x 2^-53 / 3.1 mm = 6e-13).
      ASSERT_TRUE(d.bond_lengths_classed());
      ASSERT_EQ(d.bond_length(b), std::sqrt(static_cast<double>(n)) * dx) << "bond " << b;
      ASSERT_LE(std::abs(d.bond_length(b) - len), 6e-13 * len) << "bond " << b;
    }
  EXPECT_GT(exact.size(), 256u); // what made the classes give up before
  EXPECT_EQ(offsets.size(), 22u);
  EXPECT_EQ(d.length_table.size(), offsets.size());
  EXPECT_TRUE(std::is_sorted(d.length_table.begin(), d.length_table.end()));
  EXPECT_EQ(d.bytes_per_bond(), 6.0); // 4 (neighbour) + 1 (intact) + 1 (length class)
}
