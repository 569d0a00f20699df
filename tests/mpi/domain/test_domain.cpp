// Ownership and ghost completeness of the distributed Domain, on whatever rank count ctest
// launches (1, 2, 3).
#include "icepd/domain/domain.hpp"
#include "icepd/domain/ghost_field.hpp"
#include "icepd/run/solver.hpp"
#include "scenes.hpp"

#include <gtest/gtest.h>
#include <mpi.h>

#include <algorithm>
#include <cstdint>
#include <numeric>

using namespace icepd;

namespace {

struct Built {
  Scene scene;
  PointCloud cloud;
  std::vector<int> owner;
};

Built build(PartitionMethod method) {
  Built b{parse_scene(test_scenes::pmb_box(0.2, 0.12, 0.04, 0.01, 3.015, 1), "box"), {}, {}};
  b.scene.partition = method;
  b.cloud = discretize(b.scene);
  b.owner = partition_points(MPI_COMM_WORLD, b.scene, b.cloud);
  return b;
}

void check_domain(PartitionMethod method) {
  int rank = 0, size = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &size);
  Built b = build(method);
  Domain d(MPI_COMM_WORLD, b.scene, b.cloud, b.owner, {});

  // Every point owned exactly once.
  std::vector<int> owned_count(static_cast<std::size_t>(b.cloud.size), 0), total(owned_count);
  for (long i = 0; i < d.n_owned; ++i) owned_count[d.scene_id[i]] += 1;
  MPI_Allreduce(owned_count.data(), total.data(), static_cast<int>(total.size()), MPI_INT, MPI_SUM,
                MPI_COMM_WORLD);
  for (int c : total) ASSERT_EQ(c, 1);
  for (long i = 0; i < d.n_owned; ++i) ASSERT_EQ(b.owner[d.scene_id[i]], rank);

  // Ghosts: not owned here, sorted, unique; every family member is a local point; families
  // keep scene-id order; the family equals the serial one.
  for (long g = d.n_owned; g < d.n_local(); ++g) {
    ASSERT_NE(b.owner[d.scene_id[g]], rank);
    if (g > d.n_owned) ASSERT_LT(d.scene_id[g - 1], d.scene_id[g]);
  }
  std::vector<long> rows(d.scene_id.begin(), d.scene_id.begin() + d.n_owned);
  const Families serial = build_families(b.scene, b.cloud, rows);
  for (long i = 0; i < d.n_owned; ++i) {
    ASSERT_EQ(d.bond_offset[i + 1] - d.bond_offset[i], serial.size(i));
    for (long k = 0; k < serial.size(i); ++k) {
      const std::int32_t j = d.bond_neighbor[d.bond_offset[i] + k];
      ASSERT_GE(j, 0);
      ASSERT_LT(j, d.n_local());
      ASSERT_EQ(d.scene_id[j], serial.neighbors[serial.offsets[i] + k]);
    }
  }

  // A ghost update delivers the owners' values: fill a field with f(scene id) on owned points.
  GhostField field(d, 3);
  for (long i = 0; i < d.n_owned; ++i)
    for (int c = 0; c < 3; ++c)
      field.data()[3 * i + c] = 10.0 * static_cast<double>(d.scene_id[i]) + c;
  field.exchange();
  for (long g = 0; g < d.n_local(); ++g)
    for (int c = 0; c < 3; ++c)
      ASSERT_EQ(field.data()[3 * g + c], 10.0 * static_cast<double>(d.scene_id[g]) + c)
          << "point " << g;
  // The rows are 64-byte aligned (the vector kernels' loads rely on it).
  ASSERT_EQ(reinterpret_cast<std::uintptr_t>(field.data()) % 64, 0u);

  // Natural-order scatter puts row r at scene id r.
  Vec nat = d.to_natural(field.vec(), 3);
  const PetscScalar* n = nullptr;
  VecGetArrayRead(nat, &n);
  for (long r = 0; r < d.natural_rows; ++r)
    ASSERT_EQ(n[3 * r], 10.0 * static_cast<double>(d.natural_first + r));
  VecRestoreArrayRead(nat, &n);
}

} // namespace

TEST(Domain, OwnershipAndGhostsBondGraphPartition) {
  check_domain(PartitionMethod::Points);
}
TEST(Domain, OwnershipAndGhostsCellGraphPartition) {
  check_domain(PartitionMethod::Cells);
}

TEST(Domain, PartitionIsBalanced) {
  int size = 1;
  MPI_Comm_size(MPI_COMM_WORLD, &size);
  Scene scene = parse_scene(test_scenes::pmb_box(0.3, 0.3, 0.06, 0.01, 3.015, 1), "plate");
  const PointCloud cloud = discretize(scene);
  PartitionStats stats;
  partition_points(MPI_COMM_WORLD, scene, cloud, &stats);
  // METIS's default load-imbalance tolerance is 1.03 on vertex weights.
  EXPECT_LE(stats.imbalance, 1.031);
  if (size > 1) EXPECT_GT(stats.edge_cut, 0);
}
