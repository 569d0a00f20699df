// Solver: owns the distributed state of one run (PETSc Vecs, TS) and the active force terms
// (the Plan), steps it with TSBASICSYMPLECTIC, samples the history and writes the outputs.
#pragma once

#include "icepd/domain/boundaries.hpp"
#include "icepd/domain/discretization.hpp"
#include "icepd/domain/domain.hpp"
#include "icepd/domain/ghost_field.hpp"
#include "icepd/domain/partition.hpp"
#include "icepd/io/io.hpp"
#include "icepd/models/forces.hpp"
#include "icepd/scene/scene.hpp"

#include <petscts.h>

#include <functional>
#include <iosfwd>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace icepd {

struct RunOptions {
  std::string output_dir; // empty = no output (tests)
  bool overwrite = false; // replace a previous run in output_dir
  bool quiet = false;     // no progress lines
  std::string restart;    // checkpoint file to continue from (outputs in output_dir are appended)
};

struct RunResult {
  long steps = 0;
  double time = 0.0;
  double wall_time_s = 0.0;
  double bond_updates_per_s = 0.0;
  bool interrupted = false; // stopped by SIGTERM/SIGUSR1 after writing `checkpoint`
  int stop_signal = 0;
  std::string checkpoint;
};

// Wall time per step measured by advancing real steps (Solver::measure_steps).
struct StepTiming {
  long steps = 0;              // timed steps, after one untimed warm-up step
  double seconds_per_step = 0; // the slowest rank's wall time (MPI_Wtime) / steps
  std::string failure;         // non-empty: why nothing was measured (the same on every rank)
};

class EnergyLedger;
class StabilityGuard;

class Solver {
public:
  // Collective: discretize, partition, build families, ghosts, state and the Plan.
  Solver(MPI_Comm comm, const Scene& scene);
  ~Solver();
  Solver(const Solver&) = delete;
  Solver& operator=(const Solver&) = delete;

  // The Plan and the numbers `icepd check` prints (collective; rank 0 prints), all but the
  // run-time estimate (report_estimate).
  void report(std::ostream& out) const;
  // For `icepd check` only: it changes the state, so a run's results would depend on it.
  // Collective: one warm-up step, then timed steps (with the run's stability guard) until the
  // slowest rank has spent target_seconds or max_steps were taken. A guard trip or a scene of
  // 0 steps is returned as `failure`, not thrown.
  StepTiming measure_steps(double target_seconds = 0.2, long max_steps = 20);
  // The `estimate` line: planned steps x measured time per step (rank 0 prints).
  void report_estimate(std::ostream& out, const StepTiming& timing) const;
  // Step to the end (scene time settings, capped by -ts_max_steps / -ts_max_time).
  RunResult run(const RunOptions& options);
  // Advance exactly n steps without output (tests, benchmarks).
  void advance(long n);

  const Scene& scene() const { return scene_; }
  Domain& domain() { return *domain_; }
  const PointCloud& cloud() const { return cloud_; }
  double dt() const { return dt_; }
  const std::map<std::string, double>& dt_limits() const { return dt_limits_; }
  const std::string& dt_governing_term() const { return dt_governing_; }
  const std::vector<std::pair<std::string, double>>& setup_seconds() const {
    return setup_seconds_;
  }
  const std::vector<std::unique_ptr<ForceTerm>>& terms() const { return terms_; }

  // Owned-point state in PETSc (local) order: 3 values per owned point.
  const double* displacement() const;
  const double* velocity() const;
  void restore_state() const;
  // Gather a per-point field (u, v: 3 comps; damage: 1) into scene-id order on every rank
  // (for tests on small scenes; O(N) per rank).
  std::vector<double> gather_natural(const std::string& field);
  // Energies of the current state, reduced over ranks (J).
  double kinetic_energy() const;
  double strain_energy();
  // Force on each rigid body from the last force evaluation (N, 3 per body), reduced.
  std::vector<double> body_forces() const;

  // RHS pieces (public for the PETSc callbacks). If a history sample is waiting
  // (defer_sample), this evaluation also computes the energies and then completes it.
  // velocity: the one that goes with q (velocity-dependent forces, e.g. contact dashpots);
  // null = the TS solution's, which the split symplectic schemes update in place.
  void compute_acceleration(double time, Vec q, Vec accel, bool want_energy,
                            Vec velocity = nullptr);
  long force_evaluations = 0;
  double last_energy = 0.0;
  // Energy bookkeeping of this run (src/run/stability.cpp), e.g. for checkpoints.
  EnergyLedger& energy_ledger() { return *ledger_; }

private:
  // The force evaluation itself (compute_acceleration without the deferred sample).
  void evaluate(double time, Vec q, Vec accel, bool want_energy, Vec velocity = nullptr);
  // An evaluation at u with energies that is not a step's (not counted in force_evaluations).
  void evaluate_diagnostic(double time, Vec u);
  // History samples and field snapshots without an extra force evaluation (run()): output
  // taken after step n saves its state's u and lets the first evaluation of step n + 1, which
  // with symplectic Euler (or RK) is at exactly that u, supply the energies, broken bonds,
  // contact, body forces and stress. If the next evaluation is at another u (velocity Verlet
  // drifts first), or none comes (end of the run), finish_sample() evaluates the saved u
  // itself first, as every sample did before. Either way the trajectory does not depend on
  // how often the run samples.
  void defer_sample(double time, std::function<void()> complete);
  bool at_sampled_state(Vec q) const; // collective
  void finish_sample();               // collective; no-op if none is waiting
  std::function<void()> pending_sample_;
  Vec sampled_u_ = nullptr;
  double sampled_time_ = 0.0;

  void build_terms();
  void choose_dt();
  void setup_ts();
  void set_initial_state();
  void local_field(const std::string& name, std::vector<double>& values) const;
  JsonObject setup_json() const;

  MPI_Comm comm_;
  int rank_ = 0, ranks_ = 1;
  Scene scene_;
  PointCloud cloud_;
  PartitionStats partition_stats_;
  std::vector<std::pair<std::string, double>> setup_seconds_; // rank 0's set-up phase timings
  std::unique_ptr<Domain> domain_;
  std::vector<std::unique_ptr<ForceTerm>> terms_;
  std::vector<int> prescribed_of_; // per owned point: index into prescribed_ or -1
  std::vector<Prescribed> prescribed_;
  std::vector<double> density_; // per owned point (kg/m^3); rigid points 0
  std::vector<double> force_;   // 3 per owned point, work array
  std::map<std::string, double> dt_limits_;
  std::string dt_governing_;
  double dt_ = 0.0;
  long planned_steps_ = 0;

  Vec X_ = nullptr;                     // TS solution [u | v] per rank
  std::unique_ptr<GhostField> u_ghost_; // displacement with ghosts
  IS is_u_ = nullptr, is_v_ = nullptr;
  TS ts_ = nullptr;
  mutable Vec u_view_ = nullptr, v_view_ = nullptr;
  mutable const double* u_array_ = nullptr;
  mutable const double* v_array_ = nullptr;

  std::unique_ptr<EnergyLedger> ledger_; // work of prescribed motions, dissipation

  friend struct RunMonitor;
  friend class StabilityGuard;    // src/run/stability.cpp: checks and diagnoses the state
  friend struct CheckpointAccess; // src/run/checkpoint.cpp: save and restore the state
};

} // namespace icepd
