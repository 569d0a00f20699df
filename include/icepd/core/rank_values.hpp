// Per-rank accumulators (energy sums that are reduced over the ranks only when reported) in a
// checkpoint. Saved as every rank's values so that a restart on the same rank count (the same
// METIS partition) continues each rank's own sum and the reduced totals stay bitwise those of
// an uninterrupted run; on another rank count the totals go to one rank (the reduction then
// differs from the uninterrupted run only in the last bits).
#pragma once

#include <mpi.h>

#include <cstddef>
#include <vector>

namespace icepd {

// Collective: [ranks, count, rank 0's count values, rank 1's, ...], the same on every rank.
inline std::vector<double> gather_rank_values(MPI_Comm comm, const std::vector<double>& local) {
  int ranks = 1;
  MPI_Comm_size(comm, &ranks);
  const int count = static_cast<int>(local.size());
  std::vector<double> out(2 + static_cast<std::size_t>(ranks) * local.size());
  out[0] = ranks;
  out[1] = count;
  MPI_Allgather(local.data(), count, MPI_DOUBLE, out.data() + 2, count, MPI_DOUBLE, comm);
  return out;
}

// Inverse of gather_rank_values for this rank: its own values when the rank count is the one
// that wrote them; otherwise the per-value totals over the writing ranks (summed in rank
// order) on rank `total_rank` and zeros elsewhere. Empty if `values` is not such a block.
inline std::vector<double> scatter_rank_values(MPI_Comm comm, const std::vector<double>& values,
                                               int total_rank = 0) {
  if (values.size() < 2) return {};
  int ranks = 1, rank = 0;
  MPI_Comm_size(comm, &ranks);
  MPI_Comm_rank(comm, &rank);
  const auto written_ranks = static_cast<std::size_t>(values[0]);
  const auto count = static_cast<std::size_t>(values[1]);
  if (values.size() != 2 + written_ranks * count) return {};
  std::vector<double> mine(count, 0.0);
  if (written_ranks == static_cast<std::size_t>(ranks)) {
    for (std::size_t k = 0; k < count; ++k)
      mine[k] = values[2 + static_cast<std::size_t>(rank) * count + k];
  } else if (rank == total_rank) {
    for (std::size_t r = 0; r < written_ranks; ++r)
      for (std::size_t k = 0; k < count; ++k) mine[k] += values[2 + r * count + k];
  }
  return mine;
}

} // namespace icepd
