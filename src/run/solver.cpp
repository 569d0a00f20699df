#include "icepd/run/solver.hpp"

#include "icepd/core/collective.hpp"
#include "icepd/run/monitor.hpp"
#include "icepd/run/output_dir.hpp"
#include "icepd/run/stability.hpp"

#include <algorithm>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <string>

namespace icepd {

Solver::Solver(MPI_Comm comm, const Scene& scene) : comm_(comm), scene_(scene) {
  MPI_Comm_rank(comm_, &rank_);
  MPI_Comm_size(comm_, &ranks_);
  prepare_error_agreement(comm_); // before any rank can fail alone
  // A file past `ulimit -f` must be a write error (EFBIG) that the run reports, not SIGXFSZ
  // killing one rank.
  std::signal(SIGXFSZ, SIG_IGN);
  double mark = MPI_Wtime();
  const auto lap = [&](const char* phase) {
    const double now = MPI_Wtime();
    setup_seconds_.emplace_back(phase, now - mark);
    mark = now;
  };
  plan_resources(scene_, comm_); // refuses a scene that cannot fit before allocating it
  cloud_ = discretize(scene_);
  // The state vector X holds 6 values per point (RunState): refused, with the numbers, where a
  // 32-bit PetscInt would wrap (the plan's estimate bounds the cloud; this is its exact size).
  petsc_size(cloud_.size, 6, "the state vector (displacement and velocity of every point)");
  lap("discretize");
  const std::vector<int> owner = partition_points(comm_, scene_, cloud_, &partition_stats_);
  lap("partition");
  std::vector<long> extra; // contact: every rank holds the rigid points
  if (scene_.contact.enabled)
    for (long p = 0; p < cloud_.size; ++p)
      if (scene_.bodies[cloud_.body[p]].rigid) extra.push_back(p);
  domain_ = std::make_unique<Domain>(comm_, scene_, cloud_, owner, extra);
  lap("families and ghosts");

  state_ = std::make_unique<RunState>(scene_, cloud_, *domain_,
                                      select_prescribed(scene_, cloud_, *domain_));
  terms_ = build_terms(scene_, *domain_);
  ledger_ =
      std::make_unique<EnergyLedger>(scene_, *domain_, state_->prescribed_of(), state_->density());
  time_step_ = choose_time_step(scene_, terms_, rank_);
  evaluation_ = std::make_unique<ForceEvaluation>(*state_, terms_, *ledger_);
  sample_ = std::make_unique<DeferredSample>(*state_, *evaluation_);
  stepper_ =
      std::make_unique<Stepper>(scene_, *state_, *sample_, time_step_.dt, time_step_.planned_steps);
  // -ts_dt and -ts_max_steps may have changed them: checked like time.dt and time.steps.
  const double dt = stepper_->dt();
  if (dt != time_step_.dt) {
    if (!std::isnormal(dt) || dt < 0) {
      char msg[160];
      std::snprintf(msg, sizeof msg,
                    "-ts_dt: expected a positive, finite, normal time step in s, found %.17g", dt);
      throw InputError(msg);
    }
    enforce_dt_limit(scene_, dt, time_step_.limits, "-ts_dt", rank_);
  }
  if (stepper_->max_steps() < 0) // 0 is allowed: `check` reports it, `run` takes no step
    throw InputError("-ts_max_steps: expected a step count >= 0, found " +
                     std::to_string(stepper_->max_steps()));
  time_step_.dt = dt;
  time_step_.planned_steps = stepper_->max_steps();
  lap("terms and time stepper");
}

Solver::~Solver() = default;

MonitorTarget Solver::monitor_target() {
  return {*state_, terms_, *ledger_, *evaluation_, *sample_, *stepper_};
}

CheckpointTarget Solver::checkpoint_target() {
  return {*state_, terms_, *ledger_, stepper_->ts(), time_step_.dt};
}

std::unique_ptr<StabilityGuard> Solver::make_guard() {
  return std::make_unique<StabilityGuard>(*state_, terms_, *ledger_, *evaluation_, time_step_,
                                          GuardSettings::from_options());
}

std::vector<double> Solver::body_forces() const {
  return icepd::body_forces(terms_, scene_.bodies.size(), comm_);
}

std::vector<double> Solver::gather_natural(const std::string& field) {
  std::vector<double> values;
  state_->local_field(field, terms_, values);
  const int bs = static_cast<int>(values.size() / std::max(1L, domain_->n_owned));
  const int comps =
      domain_->n_owned > 0 ? bs : (field == "displacement" || field == "velocity" ? 3 : 1);
  std::vector<double> all(static_cast<std::size_t>(comps * domain_->n_global), 0.0);
  std::vector<double> mine(all.size(), 0.0);
  for (long i = 0; i < domain_->n_owned; ++i)
    for (int c = 0; c < comps; ++c) mine[comps * domain_->scene_id[i] + c] = values[comps * i + c];
  MPI_Allreduce(mine.data(), all.data(), static_cast<int>(all.size()), MPI_DOUBLE, MPI_SUM, comm_);
  return all;
}

} // namespace icepd
