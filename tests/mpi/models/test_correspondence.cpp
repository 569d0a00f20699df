// The correspondence term on a partitioned Domain (ctest runs this on 1, 2 and 3 ranks):
// ghost A / E exchanges give F exact at every owned point, zero interior force, and the same
// bond-breaking decisions and forces as one rank owning everything (bitwise).
#include "icepd/models/correspondence.hpp"
#include "icepd/run/solver.hpp"

#include <gtest/gtest.h>
#include <mpi.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <string>

using namespace icepd;

namespace {

std::string scene_text(const std::string& failure, const std::string& stabilization) {
  return "name: corr-mpi\n"
         "lattice: {spacing: 0.01, horizon_factor: 3.015}\n"
         "materials:\n"
         "  ice: {model: correspondence, density: 900, youngs_modulus: 1.2e8, poisson_ratio: 0.3,\n"
         "        failure: " +
         failure + ", stabilization: " + stabilization +
         "}\n"
         "bodies:\n"
         "  - {name: block, material: ice, shape: {type: box, min: [0, 0, 0], "
         "max: [0.15, 0.08, 0.06]}}\n"
         "time: {steps: 1}\n";
}

struct Distributed {
  Scene scene;
  PointCloud cloud;
  std::unique_ptr<Domain> domain;
  std::unique_ptr<CorrespondenceTerm> term;
  Distributed(MPI_Comm comm, const std::string& text) : scene(parse_scene(text, "corr-mpi")) {
    cloud = discretize(scene);
    const std::vector<int> owner = partition_points(comm, scene, cloud);
    domain = std::make_unique<Domain>(comm, scene, cloud, owner, std::vector<long>{});
    term = std::make_unique<CorrespondenceTerm>(scene, *domain, 0);
  }
  // A smooth, non-affine displacement field of the reference position, for owned + ghosts.
  std::vector<double> field(double amplitude) const {
    std::vector<double> u(static_cast<std::size_t>(3 * domain->n_local()));
    for (long i = 0; i < domain->n_local(); ++i) {
      const double* x = &domain->x[3 * i];
      u[3 * i] = amplitude * (x[0] + 3 * x[0] * x[0] + std::sin(20 * x[1]) * x[2]);
      u[3 * i + 1] = amplitude * (-0.3 * x[1] + 2 * x[0] * x[1]);
      u[3 * i + 2] = amplitude * (-0.3 * x[2] + std::cos(15 * x[0]) * 0.01);
    }
    return u;
  }
  std::vector<double> force(const std::vector<double>& u) {
    std::vector<double> f(static_cast<std::size_t>(3 * domain->n_owned), 0.0);
    ForceInput in;
    in.u = u.data();
    in.force = f.data();
    term->add_forces(in);
    return f;
  }
};

} // namespace

TEST(CorrespondenceMpi, AffineExactAtEveryOwnedPoint) {
  Distributed dist(MPI_COMM_WORLD, scene_text("{type: none}", "{type: none}"));
  const double h[9] = {1e-3, 2e-4, 0, -1e-4, -3e-4, 2e-4, 0, 1e-4, 5e-4};
  std::vector<double> u(static_cast<std::size_t>(3 * dist.domain->n_local()), 0.0);
  for (long i = 0; i < dist.domain->n_local(); ++i)
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) u[3 * i + a] += h[3 * a + b] * dist.domain->x[3 * i + b];
  dist.force(u);
  double worst = 0.0;
  for (long i = 0; i < dist.domain->n_owned; ++i) {
    double F[9];
    dist.term->deformation_gradient(i, F);
    for (int k = 0; k < 9; ++k) worst = std::max(worst, std::abs(F[k] - h[k] - (k % 4 == 0)));
  }
  double global = 0.0;
  MPI_Allreduce(&worst, &global, 1, MPI_DOUBLE, MPI_MAX, MPI_COMM_WORLD);
  EXPECT_LT(global, 1e-12);
}

// Forces and bond states after breaking (equivalent strain + stabilisation, which uses the
// neighbours' H and scales too) equal those of one rank owning everything, bitwise.
TEST(CorrespondenceMpi, SameAsOneRankBitwise) {
  for (const char* failure : {"{type: equivalent_strain, critical_equivalent_strain: 0.002}",
                              "{type: critical_stretch, critical_stretch: 0.0015}"}) {
    SCOPED_TRACE(failure);
    const std::string text = scene_text(failure, "{type: silling2017, coefficient: 0.2}");
    Distributed dist(MPI_COMM_WORLD, text);
    Distributed serial(MPI_COMM_SELF, text);
    // Two evaluations: the second sees the bonds the first broke (K^-1 refreshed).
    std::vector<double> fd, fs;
    for (double amp : {1e-3, 1.5e-3}) {
      fd = dist.force(dist.field(amp));
      fs = serial.force(serial.field(amp));
    }
    // Serial results by scene id.
    std::vector<long> local_of(static_cast<std::size_t>(serial.cloud.size));
    for (long i = 0; i < serial.domain->n_owned; ++i) local_of[serial.domain->scene_id[i]] = i;
    long mismatches = 0, broken = 0;
    for (long i = 0; i < dist.domain->n_owned; ++i) {
      const long s = local_of[dist.domain->scene_id[i]];
      for (int a = 0; a < 3; ++a) mismatches += fd[3 * i + a] != fs[3 * s + a];
      const long nb = dist.domain->bond_offset[i + 1] - dist.domain->bond_offset[i];
      ASSERT_EQ(nb, serial.domain->bond_offset[s + 1] - serial.domain->bond_offset[s]);
      for (long k = 0; k < nb; ++k) {
        const std::uint8_t bd = dist.domain->bond_intact[dist.domain->bond_offset[i] + k];
        mismatches += bd != serial.domain->bond_intact[serial.domain->bond_offset[s] + k];
        broken += bd == 0;
      }
    }
    long total_mismatch = 0, total_broken = 0;
    MPI_Allreduce(&mismatches, &total_mismatch, 1, MPI_LONG, MPI_SUM, MPI_COMM_WORLD);
    MPI_Allreduce(&broken, &total_broken, 1, MPI_LONG, MPI_SUM, MPI_COMM_WORLD);
    EXPECT_EQ(total_mismatch, 0);
    EXPECT_GT(total_broken, 0); // the field breaks some bonds but not all
    EXPECT_LT(total_broken, dist.domain->global_bonds());
  }
}

// The equivalent-strain screening (families that provably cannot break are skipped) changes
// nothing: forces and bond states equal those with every family tested, bitwise, over several
// evaluations of a field that breaks bonds in part of the block; and it does skip families.
TEST(CorrespondenceMpi, FailureScreeningChangesNothing) {
  const std::string text =
      scene_text("{type: equivalent_strain, critical_equivalent_strain: 0.0035}",
                 "{type: silling2017, coefficient: 0.2}");
  Distributed screened(MPI_COMM_WORLD, text);
  Distributed full(MPI_COMM_WORLD, text);
  full.term->set_failure_screening(false);
  long mismatches = 0, skipped = 0, broken = 0;
  for (double amp : {1e-3, 1.5e-3, 2e-3, 2.5e-3}) {
    const std::vector<double> fs = screened.force(screened.field(amp));
    const std::vector<double> ff = full.force(full.field(amp));
    for (std::size_t k = 0; k < fs.size(); ++k) mismatches += fs[k] != ff[k];
    skipped += screened.term->screened_families();
    EXPECT_EQ(full.term->screened_families(), 0);
  }
  for (long b = 0; b < screened.domain->n_bonds(); ++b) {
    mismatches += screened.domain->bond_intact[b] != full.domain->bond_intact[b];
    broken += full.domain->bond_intact[b] == 0;
  }
  long total[3] = {mismatches, skipped, broken}, sum[3] = {0, 0, 0};
  MPI_Allreduce(total, sum, 3, MPI_LONG, MPI_SUM, MPI_COMM_WORLD);
  EXPECT_EQ(sum[0], 0);
  EXPECT_GT(sum[1], 0);                               // some families were skipped
  EXPECT_GT(sum[2], 0);                               // and some bonds broke
  EXPECT_LT(sum[2], screened.domain->global_bonds()); // but not all
}

// Removing broken bonds only dissipates (docs/models.md, "Removing broken bonds"): in the
// evaluation that breaks bonds, the energy stored after the break plus the dissipated energy
// equals the energy of the same state with every bond intact (the failure-free term), and the
// stored energy never exceeds it.
TEST(CorrespondenceMpi, BreakingOnlyDissipates) {
  for (const char* failure : {"{type: equivalent_strain, critical_equivalent_strain: 0.003}",
                              "{type: critical_stretch, critical_stretch: 0.0015}"}) {
    SCOPED_TRACE(failure);
    const std::string stab = "{type: silling2017, coefficient: 0.2}";
    Distributed breaking(MPI_COMM_WORLD, scene_text(failure, stab));
    Distributed intact(MPI_COMM_WORLD, scene_text("{type: none}", stab));
    const auto energy = [](Distributed& d, const std::vector<double>& u) {
      std::vector<double> f(static_cast<std::size_t>(3 * d.domain->n_owned), 0.0);
      ForceInput in;
      in.u = u.data();
      in.force = f.data();
      in.want_energy = true;
      d.term->add_forces(in);
      double local[2] = {in.energy, d.term->dissipated_energy()}, total[2] = {0, 0};
      MPI_Allreduce(local, total, 2, MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
      return std::vector<double>{total[0], total[1]};
    };
    const std::vector<double> whole = energy(intact, intact.field(1.5e-3));
    const std::vector<double> after = energy(breaking, breaking.field(1.5e-3));
    long broken = 0, reduced = 0;
    for (std::uint8_t b : breaking.domain->bond_intact) broken += b == 0;
    for (std::int32_t i : breaking.term->rows()) reduced += breaking.term->retention(i) < 1.0;
    long totals[2] = {0, 0}, locals[2] = {broken, reduced};
    MPI_Allreduce(locals, totals, 2, MPI_LONG, MPI_SUM, MPI_COMM_WORLD);
    ASSERT_GT(totals[0], 0);
    EXPECT_GT(totals[1], 0);  // some refits would have raised the energy: the rule is exercised
    EXPECT_GT(after[1], 0.0); // some energy released
    EXPECT_LT(after[0], whole[0]); // none created
    EXPECT_NEAR(after[0] + after[1], whole[0], 1e-12 * whole[0]);
    int rank = 0;
    MPI_Comm_rank(MPI_COMM_WORLD, &rank);
    if (rank == 0)
      std::printf("[ info ] %s: %ld bond sides broken, %ld points with retention < 1, stored "
                  "%.6g J + dissipated %.6g J, intact %.6g J\n",
                  failure, totals[0], totals[1], after[0], after[1], whole[0]);
  }
}
