#include "icepd/domain/domain.hpp"

#include "icepd/core/petsc_check.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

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

} // namespace

Domain::Domain(MPI_Comm comm_in, const Scene& scene, const PointCloud& cloud,
               const std::vector<int>& owner, const std::vector<long>& extra_ghosts)
    : comm(comm_in), n_global(cloud.size) {
  MPI_Comm_rank(comm, &rank);
  MPI_Comm_size(comm, &ranks);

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
  build_bond_lengths();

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

void Domain::build_bond_lengths() {
  // Two passes computing the same lengths (no 8-byte-per-bond transient at set-up): collect the
  // distinct values, giving up past 256, then index each bond into them.
  std::vector<double> table;
  bool classed = true;
  for (long i = 0; i < n_owned && classed; ++i)
    for (long b = bond_offset[i]; b < bond_offset[i + 1]; ++b) {
      const double len = reference_length(i, b);
      const auto at = std::lower_bound(table.begin(), table.end(), len);
      if (at != table.end() && *at == len) continue;
      if (table.size() == 256) {
        classed = false;
        break;
      }
      table.insert(at, len);
    }
  const auto nb = static_cast<std::size_t>(n_bonds());
  if (!classed) {
    bond_length_unclassed.resize(nb);
    for (long i = 0; i < n_owned; ++i)
      for (long b = bond_offset[i]; b < bond_offset[i + 1]; ++b)
        bond_length_unclassed[b] = reference_length(i, b);
    return;
  }
  bond_length_class.assign(nb + 8, 0);
  for (long i = 0; i < n_owned; ++i)
    for (long b = bond_offset[i]; b < bond_offset[i + 1]; ++b)
      bond_length_class[b] = static_cast<std::uint8_t>(
          std::lower_bound(table.begin(), table.end(), reference_length(i, b)) - table.begin());
  length_table = std::move(table);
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
  petsc_check(VecCreateMPI(comm, static_cast<PetscInt>(bs * n_owned), PETSC_DECIDE, &v),
              "VecCreateMPI");
  petsc_check(VecSetBlockSize(v, bs), "VecSetBlockSize");
  return v;
}

Domain::NaturalScatter& Domain::natural_scatter(int bs, Vec like) {
  auto it = natural_.find(bs);
  if (it != natural_.end()) return it->second;
  NaturalScatter ns;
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
