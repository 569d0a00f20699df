// How families are stored (issue 15 item 4): counted then filled at exact size with 4-byte ids.
#include "icepd/domain/discretization.hpp"
#include "icepd/domain/domain.hpp"
#include "scenes.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <numeric>
#include <random>
#include <type_traits>
#include <vector>

using namespace icepd;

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
