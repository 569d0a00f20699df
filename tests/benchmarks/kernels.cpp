// Google Benchmark micro-benchmarks of the force kernels on the benchmark plate
// (tests/benchmarks/plate.yaml: 60,000 points, 96.4 bonds per point): one add_forces of each
// term per iteration, on one rank, with a smooth displacement field so every bond is stretched
// a little (below the failure thresholds: the timed work is the steady-state evaluation).
// Counters: bond_evals/s counts every bond of every owned point (each bond from both ends), the
// figure LAMMPS and run-plate report. Run: build-x/tests/benchmarks/icepd_kernels
// [--benchmark_filter=pmb] [--plate_points=small] (ICEPD_SOURCE_DIR locates the scene).
#include "icepd/models/contact.hpp"
#include "icepd/run/solver.hpp"

#include <benchmark/benchmark.h>
#include <mpi.h>
#include <petscsys.h>

#include <cmath>
#include <cstdlib>
#include <map>
#include <memory>
#include <string>
#include <vector>

using namespace icepd;

namespace {

std::string source_dir() {
  if (const char* s = std::getenv("ICEPD_SOURCE_DIR")) return s;
  return ICEPD_BENCH_SOURCE_DIR;
}

// Material maps of the cases, as run-plate sets them.
const char* material_yaml(const std::string& model) {
  if (model == "pmb")
    return "{model: pmb, density: 900, youngs_modulus: 120e6, poisson_ratio: 0.25, failure: "
           "{type: critical_stretch, critical_stretch: 0.002}}";
  if (model == "lps")
    return "{model: lps, density: 900, youngs_modulus: 120e6, poisson_ratio: 0.3, failure: "
           "{type: critical_stretch, critical_stretch: 0.002}}";
  if (model == "correspondence-silling") // the paper scenes' stabilisation (inputs/paper)
    return "{model: correspondence, density: 900, youngs_modulus: 120e6, poisson_ratio: 0.3, "
           "failure: {type: equivalent_strain, critical_equivalent_strain: 0.0325}, "
           "stabilization: {type: silling2017, coefficient: 0.1}}";
  return "{model: correspondence, density: 900, youngs_modulus: 120e6, poisson_ratio: 0.3, "
         "failure: {type: equivalent_strain, critical_equivalent_strain: 0.0325}}";
}

// One plate solver per model, built on first use and kept for all benchmarks of the model.
struct Plate {
  std::unique_ptr<Solver> solver;
  std::vector<double> u, force;
};

// Cleared before PetscFinalize (the solvers hold PETSc objects).
std::map<std::string, Plate> plates;

Plate& plate(const std::string& model, bool contact) {
  const std::string key = model + (contact ? "+contact" : "");
  auto it = plates.find(key);
  if (it != plates.end()) return it->second;
  const std::string path = source_dir() + "/tests/benchmarks/plate.yaml";
  std::vector<std::string> overrides{std::string("materials.ice=") + material_yaml(model),
                                     std::string("contact={enabled: ") +
                                         (contact ? "true" : "false") + "}"};
  Scene scene = load_scene(path, overrides);
  Plate p;
  p.solver = std::make_unique<Solver>(MPI_COMM_SELF, scene);
  const Domain& d = p.solver->domain();
  p.u.assign(static_cast<std::size_t>(3 * d.n_local()), 0.0);
  // Smooth field, strains ~1e-4 (well below the failure thresholds).
  for (long k = 0; k < d.n_local(); ++k) {
    const double* x = &d.x[3 * k];
    p.u[3 * k] = 1e-5 * std::sin(6.0 * x[0]) * std::cos(5.0 * x[1]);
    p.u[3 * k + 1] = 1e-5 * std::cos(4.0 * x[0] + 3.0 * x[1]);
    p.u[3 * k + 2] = 2e-6 * std::sin(7.0 * x[1]);
  }
  p.force.assign(static_cast<std::size_t>(3 * d.n_owned), 0.0);
  return plates.emplace(key, std::move(p)).first->second;
}

void report(benchmark::State& state, const Domain& d) {
  const double bonds = static_cast<double>(d.n_bonds());
  state.counters["bond_evals/s"] =
      benchmark::Counter(bonds, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["points"] = static_cast<double>(d.n_owned);
  state.counters["bonds/point"] = bonds / static_cast<double>(d.n_owned);
}

// add_forces of the term whose name starts with `prefix`.
void term_pass(benchmark::State& state, const std::string& model, bool contact,
               const std::string& prefix, bool energy) {
  Plate& p = plate(model, contact);
  ForceTerm* term = nullptr;
  for (const auto& t : p.solver->terms())
    if (t->name().rfind(prefix, 0) == 0) term = t.get();
  if (!term) {
    state.SkipWithError(("no term " + prefix + " in this build").c_str());
    return;
  }
  for (auto _ : state) {
    ForceInput in;
    in.u = p.u.data();
    in.force = p.force.data();
    in.want_energy = energy;
    term->add_forces(in);
    benchmark::DoNotOptimize(p.force.data());
    benchmark::DoNotOptimize(in.energy);
  }
  report(state, p.solver->domain());
}

// The solver's whole right-hand side (ghost update, zero, all terms, a = f / rho).
void whole_rhs(benchmark::State& state, const std::string& model, bool contact) {
  Plate& p = plate(model, contact);
  for (auto _ : state) p.solver->advance(1);
  report(state, p.solver->domain());
}

void BM_pmb_force(benchmark::State& s) {
  term_pass(s, "pmb", false, "pmb:", false);
}
void BM_pmb_force_energy(benchmark::State& s) {
  term_pass(s, "pmb", false, "pmb:", true);
}
void BM_pmb_step(benchmark::State& s) {
  whole_rhs(s, "pmb", false);
}
void BM_lps_force(benchmark::State& s) {
  term_pass(s, "lps", false, "lps:", false);
}
void BM_lps_step(benchmark::State& s) {
  whole_rhs(s, "lps", false);
}
void BM_correspondence_force(benchmark::State& s) {
  term_pass(s, "correspondence", false, "correspondence:", false);
}
void BM_correspondence_silling_force(benchmark::State& s) {
  term_pass(s, "correspondence-silling", false, "correspondence:", false);
}
void BM_correspondence_step(benchmark::State& s) {
  whole_rhs(s, "correspondence", false);
}
void BM_contact_force(benchmark::State& s) {
  term_pass(s, "correspondence", true, "contact", false);
}
void BM_correspondence_contact_step(benchmark::State& s) {
  whole_rhs(s, "correspondence", true);
}

BENCHMARK(BM_pmb_force)->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK(BM_pmb_force_energy)->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK(BM_pmb_step)->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK(BM_lps_force)->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK(BM_lps_step)->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK(BM_correspondence_force)->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK(BM_correspondence_silling_force)->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK(BM_correspondence_step)->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK(BM_contact_force)->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK(BM_correspondence_contact_step)->Unit(benchmark::kMillisecond)->MinTime(1.0);

} // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  PetscInitialize(&argc, &argv, nullptr, nullptr);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  plates.clear();
  PetscFinalize();
  return 0;
}
