// Shared by the checkpoint sources (checkpoint_write.cpp, checkpoint_read.cpp,
// checkpoint_schedule.cpp, checkpoint_scene.cpp); private to the run layer. The file layout is
// documented in checkpoint_write.cpp and docs/reliability.md.
#pragma once

#include "icepd/domain/domain.hpp"
#include "icepd/run/checkpoint.hpp"

#include <mpi.h>

#include <algorithm>
#include <memory>
#include <string>
#include <vector>

namespace icepd {

constexpr const char* kFormat = "icepd-checkpoint";
constexpr long kFormatVersion = 1;
constexpr int kBitsPerWord = 48; // bond flags packed into doubles holding exact integers

// The largest family over all ranks (collective).
inline long max_family(const Domain& d) {
  long local = 0, global = 0;
  for (long i = 0; i < d.n_owned; ++i)
    local = std::max(local, d.bond_offset[i + 1] - d.bond_offset[i]);
  MPI_Allreduce(&local, &global, 1, MPI_LONG, MPI_MAX, d.comm);
  return global;
}

inline int words_for(long family) {
  return static_cast<int>((family + kBitsPerWord - 1) / kBitsPerWord);
}

} // namespace icepd
