#include "icepd/domain/partition.hpp"

#include <metis.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <string>
#include <type_traits>

namespace icepd {

namespace {

std::vector<idx_t> metis_kway(std::vector<idx_t>& xadj, std::vector<idx_t>& adjncy,
                              std::vector<idx_t>& vwgt, int nparts, idx_t* edge_cut) {
  idx_t nvtxs = static_cast<idx_t>(xadj.size() - 1), ncon = 1, np = nparts;
  std::vector<idx_t> part(static_cast<std::size_t>(nvtxs), 0);
  idx_t options[METIS_NOPTIONS];
  METIS_SetDefaultOptions(options);
  options[METIS_OPTION_SEED] = 12345; // deterministic partitions run to run
  options[METIS_OPTION_CONTIG] = 0;
  const int status =
      METIS_PartGraphKway(&nvtxs, &ncon, xadj.data(), adjncy.data(), vwgt.data(), nullptr, nullptr,
                          &np, nullptr, nullptr, options, edge_cut, part.data());
  if (status != METIS_OK)
    throw std::runtime_error("METIS_PartGraphKway failed with status " + std::to_string(status));
  return part;
}

// Bond graph: one vertex per point, weight = family size + 1 (rigid points weigh 1).
std::vector<int> partition_bond_graph(const Scene& scene, const PointCloud& cloud, int nparts,
                                      PartitionStats& stats) {
  std::vector<long> all(static_cast<std::size_t>(cloud.size));
  std::iota(all.begin(), all.end(), 0L);
  Families fam = build_families(scene, cloud, all);
  std::vector<idx_t> xadj(fam.offsets.begin(), fam.offsets.end());
  std::vector<idx_t> adjncy;
  if constexpr (std::is_same_v<idx_t, std::int32_t>) // METIS takes the families' own array
    adjncy = std::move(fam.neighbors);
  else
    adjncy.assign(fam.neighbors.begin(), fam.neighbors.end());
  std::vector<idx_t> vwgt(static_cast<std::size_t>(cloud.size));
  for (long p = 0; p < cloud.size; ++p) vwgt[p] = static_cast<idx_t>(fam.size(p) + 1);
  idx_t cut = 0;
  const std::vector<idx_t> part = metis_kway(xadj, adjncy, vwgt, nparts, &cut);
  stats.edge_cut = cut; // METIS counts each cut edge once (not once per end)
  std::vector<double> weight(static_cast<std::size_t>(nparts), 0.0);
  for (long p = 0; p < cloud.size; ++p) weight[part[p]] += static_cast<double>(vwgt[p]);
  const double mean = std::accumulate(weight.begin(), weight.end(), 0.0) / nparts;
  stats.imbalance = *std::max_element(weight.begin(), weight.end()) / mean;
  return std::vector<int>(part.begin(), part.end());
}

// Coarse graph: lattice cells of size ~horizon, weight = points in the cell, edges between the
// 26 neighbouring non-empty cells. Points inherit their cell's part. Memory O(cells), no bonds.
std::vector<int> partition_cell_graph(const Scene& scene, const PointCloud& cloud, int nparts,
                                      PartitionStats& stats) {
  const double cell = scene.horizon();
  double lo[3], hi[3];
  for (int a = 0; a < 3; ++a) lo[a] = hi[a] = cloud.position[a];
  for (long p = 0; p < cloud.size; ++p)
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], cloud.position[3 * p + a]);
      hi[a] = std::max(hi[a], cloud.position[3 * p + a]);
    }
  // Cells are numbered (k dims_1 + j) dims_0 + i over the bounding box, but only occupied ones
  // are stored (sorted keys): bodies far apart cost O(points), not O(box cells).
  long dims[3];
  double box_cells = 1.0;
  for (int a = 0; a < 3; ++a) {
    const double n = std::floor((hi[a] - lo[a]) / cell) + 1.0;
    box_cells *= n;
    if (!(box_cells <= 0x1p62))
      scene.fail("bodies", "expected bodies within 2^62 partition cells of " +
                               std::to_string(cell) + " m, found a span of " +
                               std::to_string(hi[a] - lo[a]) + " m along axis " +
                               std::to_string(a));
    dims[a] = static_cast<long>(n);
  }
  std::vector<long> cell_of(static_cast<std::size_t>(cloud.size));
  for (long p = 0; p < cloud.size; ++p) {
    long c[3];
    for (int a = 0; a < 3; ++a)
      c[a] = std::min(dims[a] - 1,
                      static_cast<long>(std::floor((cloud.position[3 * p + a] - lo[a]) / cell)));
    cell_of[p] = (c[2] * dims[1] + c[1]) * dims[0] + c[0];
  }
  std::vector<long> cell_ids(cell_of);
  std::sort(cell_ids.begin(), cell_ids.end());
  cell_ids.erase(std::unique(cell_ids.begin(), cell_ids.end()), cell_ids.end());
  cell_ids.shrink_to_fit();
  const auto vertex_of = [&](long c) -> long { // -1: no point in cell c
    const auto it = std::lower_bound(cell_ids.begin(), cell_ids.end(), c);
    return it != cell_ids.end() && *it == c ? static_cast<long>(it - cell_ids.begin()) : -1;
  };
  std::vector<long> vertex_of_point(static_cast<std::size_t>(cloud.size));
  std::vector<idx_t> count(cell_ids.size(), 0);
  for (long p = 0; p < cloud.size; ++p) {
    vertex_of_point[p] = vertex_of(cell_of[p]);
    ++count[vertex_of_point[p]];
  }
  std::vector<long>().swap(cell_of);
  std::vector<idx_t> xadj{0}, adjncy, vwgt;
  xadj.reserve(cell_ids.size() + 1);
  vwgt.reserve(cell_ids.size());
  for (std::size_t v = 0; v < cell_ids.size(); ++v) {
    const long c = cell_ids[v];
    const long i = c % dims[0], j = (c / dims[0]) % dims[1], k = c / (dims[0] * dims[1]);
    for (long dk = -1; dk <= 1; ++dk)
      for (long dj = -1; dj <= 1; ++dj)
        for (long di = -1; di <= 1; ++di) {
          const long ii = i + di, jj = j + dj, kk = k + dk;
          if ((di == 0 && dj == 0 && dk == 0) || ii < 0 || jj < 0 || kk < 0 || ii >= dims[0] ||
              jj >= dims[1] || kk >= dims[2])
            continue;
          const long w = vertex_of((kk * dims[1] + jj) * dims[0] + ii);
          if (w >= 0) adjncy.push_back(static_cast<idx_t>(w));
        }
    xadj.push_back(static_cast<idx_t>(adjncy.size()));
    vwgt.push_back(count[v]);
  }
  idx_t cut = 0;
  std::vector<int> cell_part(cell_ids.size(), 0);
  if (static_cast<long>(cell_ids.size()) >= nparts) {
    const std::vector<idx_t> part = metis_kway(xadj, adjncy, vwgt, nparts, &cut);
    std::copy(part.begin(), part.end(), cell_part.begin());
  } else {
    for (std::size_t v = 0; v < cell_ids.size(); ++v) cell_part[v] = static_cast<int>(v);
  }
  stats.edge_cut = cut;
  std::vector<int> owner(static_cast<std::size_t>(cloud.size));
  for (long p = 0; p < cloud.size; ++p) owner[p] = cell_part[vertex_of_point[p]];
  return owner;
}

} // namespace

std::vector<int> partition_for_parts(const Scene& scene, const PointCloud& cloud, int nparts,
                                     PartitionStats* stats_out) {
  PartitionStats stats;
  const bool bond_graph =
      scene.partition == PartitionMethod::Points ||
      (scene.partition == PartitionMethod::Auto && cloud.size <= kBondGraphPartitionLimit);
  stats.method = bond_graph ? PartitionMethod::Points : PartitionMethod::Cells;
  std::vector<int> owner(static_cast<std::size_t>(cloud.size), 0);
  if (nparts > 1)
    owner = bond_graph ? partition_bond_graph(scene, cloud, nparts, stats)
                       : partition_cell_graph(scene, cloud, nparts, stats);
  stats.points_per_rank.assign(static_cast<std::size_t>(nparts), 0);
  for (int r : owner) ++stats.points_per_rank[r];
  if (stats_out) *stats_out = stats;
  return owner;
}

std::vector<int> partition_points(MPI_Comm comm, const Scene& scene, const PointCloud& cloud,
                                  PartitionStats* stats_out) {
  int rank = 0, nparts = 1;
  MPI_Comm_rank(comm, &rank);
  MPI_Comm_size(comm, &nparts);
  if (cloud.size < nparts)
    throw InputError(scene.source_path + ": the scene has " + std::to_string(cloud.size) +
                     " points, fewer than the " + std::to_string(nparts) +
                     " MPI ranks; run on fewer ranks or refine the lattice");
  PartitionStats stats;
  const bool bond_graph =
      scene.partition == PartitionMethod::Points ||
      (scene.partition == PartitionMethod::Auto && cloud.size <= kBondGraphPartitionLimit);
  stats.method = bond_graph ? PartitionMethod::Points : PartitionMethod::Cells;
  std::vector<int> owner(static_cast<std::size_t>(cloud.size), 0);
  if (nparts > 1) {
    if (rank == 0)
      owner = bond_graph ? partition_bond_graph(scene, cloud, nparts, stats)
                         : partition_cell_graph(scene, cloud, nparts, stats);
    MPI_Bcast(owner.data(), static_cast<int>(cloud.size), MPI_INT, 0, comm);
    MPI_Bcast(&stats.edge_cut, 1, MPI_LONG, 0, comm);
  }
  stats.points_per_rank.assign(static_cast<std::size_t>(nparts), 0);
  for (int r : owner) ++stats.points_per_rank[r];
  if (nparts > 1 && !bond_graph) {
    const long mx = *std::max_element(stats.points_per_rank.begin(), stats.points_per_rank.end());
    stats.imbalance = static_cast<double>(mx) * nparts / static_cast<double>(cloud.size);
  }
  MPI_Bcast(&stats.imbalance, 1, MPI_DOUBLE, 0, comm);
  for (long n : stats.points_per_rank)
    if (n == 0) throw std::runtime_error("partition left a rank with no points; use fewer ranks");
  if (stats_out) *stats_out = stats;
  return owner;
}

} // namespace icepd
