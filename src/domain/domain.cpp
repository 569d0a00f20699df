#include "icepd/domain/domain.hpp"

#include "icepd/core/petsc_check.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <string>

namespace icepd {

namespace {

// Interleave the low 21 bits of three lattice coordinates (Z-order curve).
std::uint64_t spread(std::uint64_t v) {
  v &= 0x1fffff;
  v = (v | v << 32) & 0x1f00000000ffffULL;
  v = (v | v << 16) & 0x1f0000ff0000ffULL;
  v = (v | v << 8) & 0x100f00f00f00f00fULL;
  v = (v | v << 4) & 0x10c30c30c30c30c3ULL;
  v = (v | v << 2) & 0x1249249249249249ULL;
  return v;
}

// Distinct values over all ranks of comm, counted up to kLengthClasses + 1: an MPI_Allreduce
// whose element is [count, up to kLengthClasses + 1 ascending values] and whose operation is
// the union capped at that many (a union that reaches the cap is over the limit either way).
constexpr int kSetSlots = static_cast<int>(kLengthClasses) + 2;

void union_capped(void* in, void* inout, int* len, MPI_Datatype*) {
  for (int e = 0; e < *len; ++e) {
    const double* a = static_cast<const double*>(in) + e * kSetSlots;
    double* c = static_cast<double*>(inout) + e * kSetSlots;
    const auto na = static_cast<std::size_t>(a[0]), nc = static_cast<std::size_t>(c[0]);
    double merged[kSetSlots - 1];
    std::size_t n = 0, i = 0, j = 0;
    while ((i < na || j < nc) && n < kLengthClasses + 1) {
      if (j == nc || (i < na && a[1 + i] < c[1 + j]))
        merged[n++] = a[1 + i++];
      else if (i == na || c[1 + j] < a[1 + i])
        merged[n++] = c[1 + j++];
      else
        merged[n++] = a[1 + i++], ++j;
    }
    c[0] = static_cast<double>(n);
    std::copy_n(merged, n, c + 1);
  }
}

std::size_t distinct_over_ranks(MPI_Comm comm, const std::vector<double>& ascending) {
  std::vector<double> set(kSetSlots, 0.0), result(kSetSlots, 0.0);
  const std::size_t n = std::min(ascending.size(), kLengthClasses + 1);
  set[0] = static_cast<double>(n);
  std::copy_n(ascending.begin(), n, set.begin() + 1);
  MPI_Datatype type = MPI_DATATYPE_NULL;
  MPI_Type_contiguous(kSetSlots, MPI_DOUBLE, &type);
  MPI_Type_commit(&type);
  MPI_Op op = MPI_OP_NULL;
  MPI_Op_create(union_capped, 1, &op);
  MPI_Allreduce(set.data(), result.data(), 1, type, op, comm);
  MPI_Op_free(&op);
  MPI_Type_free(&type);
  return static_cast<std::size_t>(result[0]);
}

} // namespace

PetscInt petsc_size(long n, long bs, const char* what) {
  constexpr auto max = static_cast<long>(std::numeric_limits<PetscInt>::max());
  if (n < 0 || bs < 0 || (bs > 0 && n > max / bs))
    throw InputError(std::string(what) + " needs " + std::to_string(bs) + " x " +
                     std::to_string(n) + " entries, more than PETSc's PetscInt holds (" +
                     std::to_string(max) +
                     "); use a coarser lattice.spacing, or PETSc with 64-bit indices");
  return static_cast<PetscInt>(n * bs);
}

Domain::Domain(MPI_Comm comm_in, const Scene& scene, const PointCloud& cloud,
               const std::vector<int>& owner, const std::vector<long>& extra_ghosts)
    : comm(comm_in), n_global(cloud.size) {
  MPI_Comm_rank(comm, &rank);
  MPI_Comm_size(comm, &ranks);
  // Scene ids, PETSc point indices and every count below are at most n_global.
  petsc_size(n_global, 1, "the point numbering");

  // Owned points in Morton order of their lattice cell (locality of the bond loop).
  double lo[3] = {0, 0, 0};
  for (int a = 0; a < 3; ++a) lo[a] = cloud.size > 0 ? cloud.position[a] : 0.0;
  for (long p = 0; p < cloud.size; ++p)
    for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], cloud.position[3 * p + a]);
  std::vector<std::pair<std::uint64_t, long>> keyed;
  for (long p = 0; p < cloud.size; ++p) {
    if (owner[p] != rank) continue;
    std::uint64_t key = 0;
    for (int a = 0; a < 3; ++a) {
      const auto c = static_cast<std::uint64_t>(
          std::max(0L, std::lround((cloud.position[3 * p + a] - lo[a]) / scene.spacing)));
      key |= spread(c) << a;
    }
    keyed.emplace_back(key, p);
  }
  std::sort(keyed.begin(), keyed.end());
  n_owned = static_cast<long>(keyed.size());
  std::vector<long> owned(keyed.size());
  for (std::size_t k = 0; k < keyed.size(); ++k) owned[k] = keyed[k].second;

  long first = 0;
  MPI_Exscan(&n_owned, &first, 1, MPI_LONG, MPI_SUM, comm);
  petsc_first = rank == 0 ? 0 : first;

  std::vector<PetscInt> app(owned.begin(), owned.end()), petsc(owned.size());
  std::iota(petsc.begin(), petsc.end(), static_cast<PetscInt>(petsc_first));
  petsc_check(AOCreateBasic(comm, static_cast<PetscInt>(n_owned), app.data(), petsc.data(), &ao),
              "AOCreateBasic");

  // Families of owned points, then ghosts = members (and extra points) not owned here.
  Families fam = build_families(scene, cloud, owned);
  std::vector<std::int32_t> local_of(static_cast<std::size_t>(cloud.size), -1);
  for (long k = 0; k < n_owned; ++k) local_of[owned[k]] = static_cast<std::int32_t>(k);
  std::vector<long> ghosts;
  for (const std::int32_t q : fam.neighbors)
    if (local_of[q] < 0) ghosts.push_back(q);
  for (long q : extra_ghosts)
    if (local_of[q] < 0) ghosts.push_back(q);
  std::sort(ghosts.begin(), ghosts.end());
  ghosts.erase(std::unique(ghosts.begin(), ghosts.end()), ghosts.end());
  n_ghost = static_cast<long>(ghosts.size());
  for (long k = 0; k < n_ghost; ++k) local_of[ghosts[k]] = static_cast<std::int32_t>(n_owned + k);

  ghost_petsc_.resize(ghosts.size());
  for (std::size_t k = 0; k < ghosts.size(); ++k)
    ghost_petsc_[k] = static_cast<PetscInt>(ghosts[k]);
  petsc_check(AOApplicationToPetsc(ao, static_cast<PetscInt>(n_ghost), ghost_petsc_.data()),
              "AOApplicationToPetsc");

  scene_id = owned;
  scene_id.insert(scene_id.end(), ghosts.begin(), ghosts.end());
  const long nl = n_local();
  x.resize(static_cast<std::size_t>(3 * nl));
  body.resize(static_cast<std::size_t>(nl));
  volume.resize(static_cast<std::size_t>(nl));
  for (long k = 0; k < nl; ++k) {
    const long id = scene_id[k];
    std::copy_n(cloud.x(id), 3, &x[3 * k]);
    body[k] = cloud.body[id];
    volume[k] = cloud.volume[id];
  }

  // The families' exact-size arrays become the bonds: scene ids rewritten in place to local
  // indices (no second bond-sized array at set-up).
  bond_offset = std::move(fam.offsets);
  bond_neighbor = std::move(fam.neighbors);
  for (std::int32_t& q : bond_neighbor) q = local_of[static_cast<std::size_t>(q)];
  bond_intact.assign(bond_neighbor.size(), 1);
  build_bond_lengths(scene);

  PetscInt nat_rows = PETSC_DECIDE, nat_global = static_cast<PetscInt>(n_global);
  petsc_check(PetscSplitOwnership(comm, &nat_rows, &nat_global), "PetscSplitOwnership");
  natural_rows = nat_rows;
  long nat_first = 0;
  MPI_Exscan(&natural_rows, &nat_first, 1, MPI_LONG, MPI_SUM, comm);
  natural_first = rank == 0 ? 0 : nat_first;
}

double Domain::reference_length(long i, long b) const {
  const std::int32_t j = bond_neighbor[b];
  const double d0 = x[3 * j] - x[3 * i], d1 = x[3 * j + 1] - x[3 * i + 1],
               d2 = x[3 * j + 2] - x[3 * i + 2];
  // The FMA order GCC gave the original d0*d0 + d1*d1 + d2*d2 (-ffp-contract=fast), spelled
  // out so the lengths stay bitwise those of earlier versions and of the LPS kernels.
  return std::sqrt(std::fma(d2, d2, std::fma(d0, d0, d1 * d1)));
}

void Domain::build_bond_lengths(const Scene& scene) {
  // This rank's distinct exact lengths, ascending, collected up to one past what classes hold.
  std::vector<double> table;
  for (long i = 0; i < n_owned && table.size() <= kLengthClasses; ++i)
    for (long b = bond_offset[i]; b < bond_offset[i + 1]; ++b) {
      const double len = reference_length(i, b);
      const auto at = std::lower_bound(table.begin(), table.end(), len);
      if (at != table.end() && *at == len) continue;
      table.insert(at, len);
      if (table.size() > kLengthClasses) break;
    }
  const auto nb = static_cast<std::size_t>(n_bonds());
  // Decided on the union over all ranks, so the lengths a bond gets never depend on the
  // partition or the rank count.
  if (distinct_over_ranks(comm, table) <= kLengthClasses) {
    // The exact doubles, rounding variants included (bitwise what every version gave).
    bond_length_class.assign(nb + 8, 0);
    for (long i = 0; i < n_owned; ++i)
      for (long b = bond_offset[i]; b < bond_offset[i + 1]; ++b)
        bond_length_class[b] = static_cast<std::uint8_t>(
            std::lower_bound(table.begin(), table.end(), reference_length(i, b)) - table.begin());
    length_table = std::move(table);
    return;
  }
  std::vector<double>().swap(table);
  // Too many rounding variants (a fine lattice, or bodies far from the origin): class bonds by
  // their integer lattice offset (a, b, c), |xi| = sqrt(a^2 + b^2 + c^2) dx, if every bond on
  // every rank is one. A jittered cloud is not: one exact double per bond, as before.
  const double dx = scene.spacing;
  std::vector<long> squares; // distinct a^2 + b^2 + c^2 of this rank, ascending
  int lattice = scene.jitter == 0.0 ? 1 : 0;
  for (long i = 0; i < n_owned && lattice; ++i)
    for (long b = bond_offset[i]; b < bond_offset[i + 1]; ++b) {
      const long n = lattice_offset_square(i, b, dx);
      if (n < 0) {
        lattice = 0;
        break;
      }
      const auto at = std::lower_bound(squares.begin(), squares.end(), n);
      if (at == squares.end() || *at != n) squares.insert(at, n);
    }
  MPI_Allreduce(MPI_IN_PLACE, &lattice, 1, MPI_INT, MPI_MIN, comm);
  const auto offset_length = [dx](long n) { return std::sqrt(static_cast<double>(n)) * dx; };
  if (lattice && squares.size() <= kLengthClasses) {
    bond_length_class.assign(nb + 8, 0);
    for (long i = 0; i < n_owned; ++i)
      for (long b = bond_offset[i]; b < bond_offset[i + 1]; ++b)
        bond_length_class[b] = static_cast<std::uint8_t>(
            std::lower_bound(squares.begin(), squares.end(), lattice_offset_square(i, b, dx)) -
            squares.begin());
    length_table.reserve(squares.size());
    for (long n : squares) length_table.push_back(offset_length(n));
    return;
  }
  // Per bond: the offset lengths (a horizon past ~17 dx has over 256 offsets), else exact.
  bond_length_unclassed.resize(nb);
  for (long i = 0; i < n_owned; ++i)
    for (long b = bond_offset[i]; b < bond_offset[i + 1]; ++b)
      bond_length_unclassed[b] =
          lattice ? offset_length(lattice_offset_square(i, b, dx)) : reference_length(i, b);
}

long Domain::lattice_offset_square(long i, long b, double dx) const {
  const std::int32_t j = bond_neighbor[b];
  long n = 0;
  for (int a = 0; a < 3; ++a) {
    const double d = x[3 * j + a] - x[3 * i + a];
    const double steps = std::nearbyint(d / dx);
    // Lattice positions differ by whole spacings up to rounding (1e-16 relative to the
    // coordinates: far below 1e-6 dx for any body within 1e7 dx of the origin).
    if (!(std::abs(d - steps * dx) <= 1e-6 * dx)) return -1;
    const auto s = static_cast<long>(steps);
    n += s * s;
  }
  return n;
}

double Domain::bytes_per_bond() const {
  return static_cast<double>(sizeof(std::int32_t) + sizeof(std::uint8_t)) +
         (bond_length_class.empty() ? static_cast<double>(sizeof(double)) : 1.0);
}

Domain::~Domain() {
  for (auto& [bs, ns] : natural_) {
    VecScatterDestroy(&ns.scatter);
    VecDestroy(&ns.natural);
  }
  AODestroy(&ao);
}

long Domain::global_bonds() const {
  long local = n_bonds(), total = 0;
  MPI_Allreduce(&local, &total, 1, MPI_LONG, MPI_SUM, comm);
  return total;
}

void Domain::damage(std::vector<double>& out) const {
  out.resize(static_cast<std::size_t>(n_owned));
  for (long i = 0; i < n_owned; ++i) {
    const long begin = bond_offset[i], end = bond_offset[i + 1];
    long broken = 0;
    for (long b = begin; b < end; ++b) broken += bond_intact[b] ? 0 : 1;
    out[i] = end > begin ? static_cast<double>(broken) / static_cast<double>(end - begin) : 0.0;
  }
}

Vec Domain::make_global(int bs) const {
  Vec v = nullptr;
  petsc_size(n_global, bs, "a vector of the points"); // the global size PETSc sums up
  petsc_check(VecCreateMPI(comm, static_cast<PetscInt>(bs * n_owned), PETSC_DECIDE, &v),
              "VecCreateMPI");
  petsc_check(VecSetBlockSize(v, bs), "VecSetBlockSize");
  return v;
}

Domain::NaturalScatter& Domain::natural_scatter(int bs, Vec like) {
  auto it = natural_.find(bs);
  if (it != natural_.end()) return it->second;
  NaturalScatter ns;
  petsc_size(n_global, bs, "a natural-order vector of the points");
  std::vector<PetscInt> rows(static_cast<std::size_t>(natural_rows));
  std::iota(rows.begin(), rows.end(), static_cast<PetscInt>(natural_first));
  std::vector<PetscInt> from(rows);
  petsc_check(AOApplicationToPetsc(ao, static_cast<PetscInt>(natural_rows), from.data()),
              "AOApplicationToPetsc");
  IS is_from = nullptr, is_to = nullptr;
  petsc_check(ISCreateBlock(comm, bs, static_cast<PetscInt>(natural_rows), from.data(),
                            PETSC_COPY_VALUES, &is_from),
              "ISCreateBlock");
  petsc_check(ISCreateBlock(comm, bs, static_cast<PetscInt>(natural_rows), rows.data(),
                            PETSC_COPY_VALUES, &is_to),
              "ISCreateBlock");
  petsc_check(
      VecCreateMPI(comm, static_cast<PetscInt>(bs * natural_rows), PETSC_DECIDE, &ns.natural),
      "VecCreateMPI");
  petsc_check(VecScatterCreate(like, is_from, ns.natural, is_to, &ns.scatter), "VecScatterCreate");
  ISDestroy(&is_from);
  ISDestroy(&is_to);
  return natural_.emplace(bs, ns).first->second;
}

Vec Domain::to_natural(Vec petsc_ordered, int bs) {
  NaturalScatter& ns = natural_scatter(bs, petsc_ordered);
  petsc_check(
      VecScatterBegin(ns.scatter, petsc_ordered, ns.natural, INSERT_VALUES, SCATTER_FORWARD),
      "VecScatterBegin");
  petsc_check(VecScatterEnd(ns.scatter, petsc_ordered, ns.natural, INSERT_VALUES, SCATTER_FORWARD),
              "VecScatterEnd");
  return ns.natural;
}

void Domain::from_natural(const double* natural_values, int bs, Vec petsc_ordered) {
  NaturalScatter& ns = natural_scatter(bs, petsc_ordered);
  PetscScalar* a = nullptr;
  petsc_check(VecGetArray(ns.natural, &a), "VecGetArray");
  std::copy_n(natural_values, bs * natural_rows, a);
  petsc_check(VecRestoreArray(ns.natural, &a), "VecRestoreArray");
  petsc_check(
      VecScatterBegin(ns.scatter, ns.natural, petsc_ordered, INSERT_VALUES, SCATTER_REVERSE),
      "VecScatterBegin");
  petsc_check(VecScatterEnd(ns.scatter, ns.natural, petsc_ordered, INSERT_VALUES, SCATTER_REVERSE),
              "VecScatterEnd");
}

std::vector<double> Domain::natural_block(const double* owned, int bs) {
  Vec g = make_global(bs);
  PetscScalar* a = nullptr;
  petsc_check(VecGetArray(g, &a), "VecGetArray");
  std::copy_n(owned, bs * n_owned, a);
  petsc_check(VecRestoreArray(g, &a), "VecRestoreArray");
  Vec nat = to_natural(g, bs);
  const PetscScalar* na = nullptr;
  petsc_check(VecGetArrayRead(nat, &na), "VecGetArrayRead");
  std::vector<double> out(na, na + bs * natural_rows);
  petsc_check(VecRestoreArrayRead(nat, &na), "VecRestoreArrayRead");
  VecDestroy(&g);
  return out;
}

void Domain::padded_positions(const double* u, double* y4) const {
  const long n = n_local();
  for (long k = 0; k < n; ++k) {
    y4[4 * k] = x[3 * k] + u[3 * k];
    y4[4 * k + 1] = x[3 * k + 1] + u[3 * k + 1];
    y4[4 * k + 2] = x[3 * k + 2] + u[3 * k + 2];
    y4[4 * k + 3] = 0.0;
  }
}

std::vector<double> Domain::owned_from_natural(const std::vector<double>& natural, int bs) {
  Vec g = make_global(bs);
  from_natural(natural.data(), bs, g);
  const PetscScalar* a = nullptr;
  petsc_check(VecGetArrayRead(g, &a), "VecGetArrayRead");
  std::vector<double> out(a, a + bs * n_owned);
  petsc_check(VecRestoreArrayRead(g, &a), "VecRestoreArrayRead");
  VecDestroy(&g);
  return out;
}

} // namespace icepd
