// Partition: which rank owns each point. METIS k-way on the bond graph (vertex weight =
// family size + 1), or on a coarse graph of lattice cells for runs too large to hold every
// bond on one rank. Computed on rank 0 and broadcast; deterministic for a given rank count.
#pragma once

#include "icepd/domain/discretization.hpp"
#include "icepd/scene/scene.hpp"

#include <mpi.h>

#include <vector>

namespace icepd {

struct PartitionStats {
  PartitionMethod method = PartitionMethod::Points; // the graph actually partitioned
  long edge_cut = 0;      // bonds (points method) or cell adjacencies (cells) cut
  double imbalance = 1.0; // max rank weight / mean rank weight
  std::vector<long> points_per_rank;
};

// Returns owner rank of every point (size cloud.size). Collective over comm.
std::vector<int> partition_points(MPI_Comm comm, const Scene& scene, const PointCloud& cloud,
                                  PartitionStats* stats = nullptr);

// The same partition for nparts parts computed here without MPI (what rank 0 of an nparts-rank
// run computes), for offline communication models (tests/benchmarks/ghost-model).
std::vector<int> partition_for_parts(const Scene& scene, const PointCloud& cloud, int nparts,
                                     PartitionStats* stats = nullptr);

} // namespace icepd
