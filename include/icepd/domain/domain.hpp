// Domain: what one rank holds of the discretized scene after partitioning. Owned points are
// numbered 0..n_owned-1 (PETSc numbering: petsc_first + local index), ordered along a Morton
// curve for locality; ghosts follow as n_owned..n_local-1, sorted by scene id. This is exactly
// the local form of a PETSc ghosted Vec. Bonds of owned points are CSR with 32-bit local
// neighbour indices, each family sorted by the neighbours' scene ids (the fixed summation
// order that makes results independent of the partition).
#pragma once

#include "icepd/domain/discretization.hpp"
#include "icepd/domain/partition.hpp"
#include "icepd/scene/scene.hpp"

#include <petscao.h>
#include <petscvec.h>

#include <cstdint>
#include <map>
#include <vector>

namespace icepd {

// n x bs as a PetscInt: the entries of a Vec (or the indices of an IS) with bs values for each
// of n points. InputError with the numbers when that does not fit this PETSc's PetscInt (32 bits
// unless PETSc was built with 64-bit indices, Debian petsc64-dev); `what` names the vector.
PetscInt petsc_size(long n, long bs, const char* what);

// Distinct bond lengths a 1-byte class holds.
inline constexpr std::size_t kLengthClasses = 256;

class Domain {
public:
  // Collective. extra_ghosts: scene ids every rank must hold as ghosts if not owned (the
  // points of rigid bodies, needed by the contact pass).
  Domain(MPI_Comm comm, const Scene& scene, const PointCloud& cloud, const std::vector<int>& owner,
         const std::vector<long>& extra_ghosts);
  ~Domain();
  Domain(const Domain&) = delete;
  Domain& operator=(const Domain&) = delete;

  MPI_Comm comm = MPI_COMM_NULL;
  int rank = 0, ranks = 1;
  long n_global = 0;
  long n_owned = 0, n_ghost = 0;
  long petsc_first = 0;
  long n_local() const { return n_owned + n_ghost; }

  // Per local point (owned then ghost).
  std::vector<long> scene_id;
  std::vector<double> x; // 3 per point, reference position
  std::vector<int> body;
  std::vector<double> volume;

  // Bonds of owned points.
  std::vector<long> bond_offset;           // n_owned + 1
  std::vector<std::int32_t> bond_neighbor; // local index of the other end
  std::vector<std::uint8_t> bond_intact;   // 1 = intact, 0 = broken (irreversible)
  long n_bonds() const { return static_cast<long>(bond_neighbor.size()); }

  // Bond length |xi| (m), stored compactly in a 1-byte class per bond into length_table:
  // - when all bonds of the scene (over every rank) have at most 256 distinct lengths (175 on the
  //   benchmark plate at dx = 10 mm, rounding variants of min + (i + 1/2) dx included), the table
  //   holds the exact doubles sqrt(dx^2 + dy^2 + dz^2) of the reference positions;
  // - beyond that (dx <= 5 mm on the plate), bonds of a regular lattice are classed by their
  //   integer lattice offset (a, b, c): the table holds sqrt(a^2 + b^2 + c^2) dx, which differs
  //   from each variant's exact double only by the rounding of the positions (~1e-16 of the
  //   coordinates; 8 classes at delta = 3 dx, 22 at 5 dx);
  // - a jittered cloud (or over 256 offsets, a horizon past ~17 dx) leaves bond_length_class
  //   empty and keeps one double per bond in bond_length_unclassed (exact, or the offset's).
  // The choice depends only on the scene, never on the partition or the rank count.
  std::vector<std::uint8_t> bond_length_class; // n_bonds + 8: 8-byte vector loads stay inside
  std::vector<double> length_table;            // distinct lengths, ascending (empty: unclassed)
  std::vector<double> bond_length_unclassed;   // per bond, only when unclassed
  bool bond_lengths_classed() const { return !bond_length_class.empty(); }
  double bond_length(long b) const {
    return bond_length_class.empty() ? bond_length_unclassed[static_cast<std::size_t>(b)]
                                     : length_table[bond_length_class[static_cast<std::size_t>(b)]];
  }
  // The same lookup as a value for kernels: length[b] reads class + table or the plain array.
  struct BondLengths {
    const std::uint8_t* length_class = nullptr; // null: unclassed
    const double* table = nullptr;              // length_table, or the per-bond array
    double operator[](long b) const { return length_class ? table[length_class[b]] : table[b]; }
  };
  BondLengths bond_lengths() const {
    return bond_length_class.empty() ? BondLengths{nullptr, bond_length_unclassed.data()}
                                     : BondLengths{bond_length_class.data(), length_table.data()};
  }
  // Bytes this rank's Domain keeps per bond (neighbour, length, intact flag).
  double bytes_per_bond() const;
  long global_bonds() const; // collective

  // Damage per owned point: broken fraction of its initial family (0 for empty families).
  void damage(std::vector<double>& out) const;

  // Current positions x + u of every local point as padded rows (x, y, z, 0): the layout the
  // vector bond kernels load with one 256-bit read per neighbour. y4 holds 4 * n_local().
  void padded_positions(const double* u, double* y4) const;
  // Plain (unghosted) Vec with the same parallel layout.
  Vec make_global(int bs) const;
  // Natural (scene-id) order block of this rank, for output and checkpoints.
  long natural_first = 0, natural_rows = 0;
  // Scatter a PETSc-ordered Vec of block size bs into a natural-ordered Vec (created here on
  // first use, size natural_rows*bs) and return it (owned by the Domain; do not destroy).
  Vec to_natural(Vec petsc_ordered, int bs);
  // Reverse: natural-ordered values (natural_rows*bs) into a PETSc-ordered Vec.
  void from_natural(const double* natural_values, int bs, Vec petsc_ordered);
  // Owned values (bs per owned point, local order) -> this rank's natural block, and back.
  std::vector<double> natural_block(const double* owned, int bs);
  std::vector<double> owned_from_natural(const std::vector<double>& natural, int bs);
  AO ao = nullptr; // scene id (application) <-> PETSc point index

  const std::vector<PetscInt>& ghost_points() const { return ghost_petsc_; }

private:
  double reference_length(long i, long b) const; // |x_j - x_i| of bond b of owned point i
  // a^2 + b^2 + c^2 of bond b's offset in lattice spacings, or -1 if it is no whole offset.
  long lattice_offset_square(long i, long b, double dx) const;
  void build_bond_lengths(const Scene& scene); // collective

  std::vector<PetscInt> ghost_petsc_;
  struct NaturalScatter {
    Vec natural = nullptr;
    VecScatter scatter = nullptr;
  };
  std::map<int, NaturalScatter> natural_;
  NaturalScatter& natural_scatter(int bs, Vec like);
};

} // namespace icepd
