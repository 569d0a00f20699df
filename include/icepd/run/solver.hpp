// Solver: one run. It sets up the pieces (docs/architecture.md, "One run") and owns
// them: the Domain, the RunState ([u | v] and what turns forces into accelerations), the
// Plan's terms and time step, the energy ledger, the force evaluation, the deferred sample and
// the PETSc time stepper. run() drives them with the monitor, guard and checkpoints.
#pragma once

#include "icepd/core/petsc_check.hpp"
#include "icepd/domain/boundaries.hpp"
#include "icepd/domain/discretization.hpp"
#include "icepd/domain/domain.hpp"
#include "icepd/domain/partition.hpp"
#include "icepd/io/json.hpp"
#include "icepd/models/forces.hpp"
#include "icepd/run/deferred_sample.hpp"
#include "icepd/run/energy_ledger.hpp"
#include "icepd/run/evaluation.hpp"
#include "icepd/run/plan.hpp"
#include "icepd/run/run_state.hpp"
#include "icepd/run/stepper.hpp"
#include "icepd/scene/scene.hpp"

#include <petscts.h>

#include <exception>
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
  long remaining_steps = 0;    // planned steps left when measuring began (all of them, or
                               // those after a restart's checkpoint)
  double seconds_per_step = 0; // the slowest rank's wall time (MPI_Wtime) / steps
  std::string failure;         // non-empty: why nothing was measured (the same on every rank)
};

class OutputLock;
class RunMonitor;
class StabilityGuard;
struct CheckpointTarget;
struct MonitorTarget;

class Solver {
public:
  // Collective: discretize, partition, build families, ghosts, state and the Plan.
  Solver(MPI_Comm comm, const Scene& scene);
  ~Solver();
  Solver(const Solver&) = delete;
  Solver& operator=(const Solver&) = delete;

  // `icepd check` (src/run/report.cpp). The Plan and the numbers it prints (collective; rank 0
  // prints), all but the run-time estimate (report_estimate).
  void report(std::ostream& out) const;
  // For `icepd check` only: it changes the state, so a run's results would depend on it.
  // Collective: one warm-up step, then timed steps (with the run's stability guard) until the
  // slowest rank has spent target_seconds or max_steps were taken. A guard trip or a scene of
  // 0 steps is returned as `failure`, not thrown.
  StepTiming measure_steps(double target_seconds = 0.2, long max_steps = 20);
  // `icepd check --restart`: the checks `run --restart` makes before it writes (the
  // checkpoint against this scene, dir's history.h5 rows and fields.h5), read-only; the
  // checkpoint is loaded, so measure_steps times the steps the restart would take. Collective;
  // throws InputError as the run would. Returns the `restart` report line.
  std::string check_restart(const std::string& dir, const std::string& checkpoint);
  // The `estimate` line: steps left x measured time per step (rank 0 prints).
  void report_estimate(std::ostream& out, const StepTiming& timing) const;
  // Step to the end (scene time settings, capped by -ts_max_steps / -ts_max_time), with
  // outputs in options.output_dir (src/run/run.cpp).
  RunResult run(const RunOptions& options);
  // Advance exactly n steps without output (tests, benchmarks).
  void advance(long n) { stepper_->advance(n); }

  const Scene& scene() const { return scene_; }
  Domain& domain() { return *domain_; }
  const PointCloud& cloud() const { return cloud_; }
  double dt() const { return time_step_.dt; }
  const std::map<std::string, double>& dt_limits() const { return time_step_.limits; }
  const std::string& dt_governing_term() const { return time_step_.governing; }
  const std::vector<std::pair<std::string, double>>& setup_seconds() const {
    return setup_seconds_;
  }
  const Terms& terms() const { return terms_; }

  // Owned-point state in PETSc (local) order: 3 values per owned point.
  const double* displacement() const { return state_->displacement(); }
  const double* velocity() const { return state_->velocity(); }
  void restore_state() const { state_->restore(); }
  // Gather a per-point field (u, v: 3 comps; damage: 1) into scene-id order on every rank
  // (for tests on small scenes; O(N) per rank).
  std::vector<double> gather_natural(const std::string& field);
  // Energies of the current state, reduced over ranks (J).
  double kinetic_energy() const { return state_->kinetic_energy(); }
  double strain_energy() { return evaluation_->strain_energy(stepper_->time()); }
  // Force on each rigid body from the last force evaluation (N, 3 per body), reduced.
  std::vector<double> body_forces() const;

  // The momentum RHS, as the PETSc callbacks evaluate it (DeferredSample::evaluate).
  void compute_acceleration(double time, Vec q, Vec accel, bool want_energy,
                            Vec velocity = nullptr) {
    sample_->evaluate(time, q, accel, want_energy, velocity);
  }
  // Force evaluations of steps so far.
  long force_evaluations() const { return evaluation_->count(); }
  // Energy bookkeeping of this run (src/run/energy_ledger.cpp), e.g. for checkpoints.
  EnergyLedger& energy_ledger() { return *ledger_; }

private:
  // What the monitor, guard and checkpoints work on.
  MonitorTarget monitor_target();
  CheckpointTarget checkpoint_target();
  std::unique_ptr<StabilityGuard> make_guard();

  // run()'s steps (src/run/run.cpp).
  struct Stepping {
    long first_evaluation = 0; // force_evaluations() before
    double wall = 0.0, cpu_max = 0.0;
    std::exception_ptr failure;
  };
  void open_outputs(RunMonitor& mon, const RunOptions& options);
  Stepping advance_monitored(RunMonitor& mon);
  RunResult finish(RunMonitor& mon, const RunOptions& options, Stepping& stepping);
  void write_run_json(const std::string& dir, const RunResult& result, const Stepping& stepping,
                      long total_bonds) const;
  // Collective: write_run_json on rank 0, its failure agreed.
  void write_run_json_collectively(const std::string& dir, const RunResult& result,
                                   const Stepping& stepping) const;

  // First member: PETSc errors anywhere in the run are captured for petsc_check (one line),
  // not printed as PETSc's error block, until the Solver is gone.
  PetscErrorCapture petsc_errors_;
  MPI_Comm comm_;
  int rank_ = 0, ranks_ = 1;
  Scene scene_;
  PointCloud cloud_;
  PartitionStats partition_stats_;
  std::vector<std::pair<std::string, double>> setup_seconds_; // rank 0's set-up phase timings
  std::unique_ptr<Domain> domain_;
  std::unique_ptr<RunState> state_;
  Terms terms_;
  std::unique_ptr<EnergyLedger> ledger_; // work of prescribed motions, dissipation
  TimeStep time_step_;
  std::unique_ptr<ForceEvaluation> evaluation_;
  std::unique_ptr<DeferredSample> sample_;
  std::unique_ptr<Stepper> stepper_;
  std::unique_ptr<OutputLock> output_lock_; // held from open_outputs to the end of run()
};

} // namespace icepd
