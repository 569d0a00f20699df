// Numerical stability: the dt-limit check and the run-time guard (NaN/Inf, too large a step,
// runaway kinetic energy); the energy-balance bookkeeping is energy_ledger.hpp.
// docs/stability.md states the thresholds.
#pragma once

#include "icepd/run/energy_ledger.hpp"
#include "icepd/run/evaluation.hpp"
#include "icepd/run/plan.hpp"
#include "icepd/run/run_state.hpp"
#include "icepd/scene/scene.hpp"

#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace icepd {

// The run-time guard stopped the run. Thrown on every rank with the same one-line message.
class StabilityError : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

// Exit status of `icepd run` when the guard stopped it (EX_SOFTWARE would be 70; 3 is short
// and distinct from input errors, 2).
constexpr int kExitUnstable = 3;

// Refuse (Scene::fail on time.dt) a dt above the smallest term limit unless
// time.allow_unstable_dt, else warn on rank 0. `source` says where the dt came from
// ("time.dt", "-ts_dt"). The message names the governing term and its limit.
void enforce_dt_limit(const Scene& scene, double dt, const std::map<std::string, double>& limits,
                      const std::string& source, int rank);

// Thresholds of the run-time guard; defaults documented in docs/stability.md. PETSc options
// override them: -icepd_guard_every N, -icepd_guard_max_step F, -icepd_guard_runaway F.
// Test hooks (documented as such): -icepd_inject_nan STEP, -icepd_inject_runaway STEP,
// -icepd_inject_point SCENE_ID (default: the middle point).
struct GuardSettings {
  long every = 1;                 // steps between checks
  double max_step_fraction = 0.5; // stop if |v| dt > fraction * dx at any point
  double runaway_factor = 1e3;    // stop if KE > factor * max(|E0|, |W_ext|, ledger floor)
  long inject_nan_step = -1, inject_runaway_step = -1, inject_point = -1;
  static GuardSettings from_options();
};

// Collective per check: one pass over the owned points and one MPI_Allreduce of 9 doubles.
class StabilityGuard {
public:
  // The guard reads and (test hooks, restore_last_good) writes `state`, evaluates through
  // `evaluation` (the reference energy) and `terms` (a trip's force attribution).
  StabilityGuard(RunState& state, const Terms& terms, EnergyLedger& ledger,
                 ForceEvaluation& evaluation, const TimeStep& time_step,
                 const GuardSettings& settings);
  ~StabilityGuard();
  StabilityGuard(const StabilityGuard&) = delete;
  StabilityGuard& operator=(const StabilityGuard&) = delete;
  // Throws StabilityError (every rank) when a check fails; keeps the last good u, v.
  void check(long step, double time);
  bool tripped() const { return tripped_; }
  const std::string& message() const { return message_; }
  long last_good_step() const { return good_step_; }
  double last_good_time() const { return good_time_; }
  bool has_last_good() const { return good_step_ >= 0; }
  // Copy the last good u, v into the run's state (for the diagnostic snapshot).
  void restore_last_good();
  // Collective: write guard.json (rank 0) with the message and the diagnostic snapshots'
  // steps (the field writer marks those snapshots, FieldWriter::mark_diagnostic).
  void write_report(const std::string& dir, const std::vector<long>& diagnostic_steps) const;

private:
  [[noreturn]] void trip(long step, double time, const std::string& quantity, long scene_id,
                         const std::string& detail);
  std::string attribute_forces(long scene_id);
  RunState& state_;
  const Terms& terms_;
  EnergyLedger& ledger_;
  ForceEvaluation& evaluation_;
  const TimeStep& time_step_;
  GuardSettings settings_;
  std::vector<double> good_u_, good_v_;
  long good_step_ = -1;
  double good_time_ = 0.0;
  bool tripped_ = false;
  std::string message_;
  long trip_step_ = -1;
  double trip_time_ = 0.0;
  std::string trip_quantity_;
  long trip_point_ = -1;
  double reference_energy_ = 0.0; // max(|E0|, |W_ext|, floor) at the last check
  MPI_Op op_ = MPI_OP_NULL;
};

} // namespace icepd
