// Solver::run, a recipe of named steps: prepare the output directory, open the writers (and
// continue a restarted run's), attach the guard and checkpoints, advance under the monitor,
// finish (the guard's evidence, the final snapshot, run.json).
#include "icepd/core/collective.hpp"
#include "icepd/core/petsc_check.hpp"
#include "icepd/core/provenance.hpp"
#include "icepd/core/timing.hpp"
#include "icepd/core/version.hpp"
#include "icepd/io/json.hpp"
#include "icepd/io/text_file.hpp"
#include "icepd/run/monitor.hpp"
#include "icepd/run/output_dir.hpp"
#include "icepd/run/solver.hpp"
#include "icepd/run/stability.hpp"

#include <filesystem>
#include <iomanip>
#include <sstream>
#include <system_error>

namespace icepd {

RunResult Solver::run(const RunOptions& options) {
  RunMonitor mon(monitor_target(), options.quiet);
  if (!options.output_dir.empty()) open_outputs(mon, options);
  mon.set_guard(make_guard());
  Stepping stepping = advance_monitored(mon);
  RunResult result = finish(mon, options, stepping);
  output_lock_.reset();
  return result;
}

void Solver::open_outputs(RunMonitor& mon, const RunOptions& options) {
  namespace fs = std::filesystem;
  const std::string& dir = options.output_dir;
  const bool restart = !options.restart.empty();
  // A checkpoint is checked against this scene (and loaded) before anything in dir changes.
  const CheckpointInfo info =
      restart ? load_checkpoint(checkpoint_target(), options.restart) : CheckpointInfo{};
  // The rows history.h5 would keep are checked under the directory's lock, before anything
  // in dir is opened for writing.
  const auto history_check = [&] {
    if (!restart) return std::string();
    const std::string history = restart_history_problem(info, dir);
    return history.empty() ? restart_fields_problem(dir, domain_->n_global) : history;
  };
  output_lock_ = std::make_unique<OutputLock>(
      prepare_output_dir(comm_, scene_, dir, options.overwrite, restart, history_check));
  mon.open_writers(dir, restart);
  if (restart) {
    restart_history(comm_, info, *mon.history());
    std::error_code ec;
    if (rank_ == 0) fs::remove(fs::path(dir) / "run.json", ec); // running again: not complete
  }
  mon.set_checkpoints(
      std::make_unique<CheckpointSchedule>(checkpoint_target(), dir, mon.history(), options.quiet));
}

std::string Solver::check_restart(const std::string& dir, const std::string& checkpoint) {
  // What open_outputs checks before it writes, in the same order, without the lock's writes.
  const CheckpointInfo info = load_checkpoint(checkpoint_target(), checkpoint);
  std::string problem;
  if (rank_ == 0) {
    problem = restart_history_problem(info, dir);
    if (problem.empty()) problem = restart_fields_problem(dir, domain_->n_global);
  }
  throw_if_any<InputError>(comm_, problem);
  std::ostringstream line; // a path of any length
  line << std::setprecision(6) << "restart      would resume from " << info.path << " (step "
       << info.step << ", t = " << info.time << " s; history.h5 keeps " << info.history_rows
       << " rows, fields.h5 readable); nothing written\n";
  return line.str();
}

Solver::Stepping Solver::advance_monitored(RunMonitor& mon) {
  Stepping s;
  mon.attach();
  const long step0 = stepper_->step();
  s.first_evaluation = force_evaluations();
  MPI_Barrier(comm_);
  const double t0 = MPI_Wtime();
  const double cpu0 = process_cpu_seconds();
  std::string local_error; // a failure of this rank alone (the callbacks agree on theirs)
  try {
    advance(time_step_.planned_steps - step0);
    sample_->finish(); // a sample after the last step the TS took (e.g. stopped by a signal)
  } catch (const CollectiveError&) {
    s.failure = std::current_exception();
  } catch (const StabilityError&) {
    s.failure = std::current_exception();
  } catch (const std::exception& e) {
    s.failure = std::current_exception();
    local_error = e.what();
  }
  // Every rank leaves with the same outcome (a guard trip or a callback's failure already is).
  const std::string agreed = agree_on_failure(comm_, local_error);
  if (!agreed.empty()) s.failure = std::make_exception_ptr(CollectiveError(agreed));
  if (s.failure) sample_->drop(); // an evaluation failed: its sample is not completed
  s.wall = MPI_Wtime() - t0;
  // CPU time of the stepping loop on the busiest rank: what a loaded, shared box still
  // measures faithfully (tests/benchmarks/run-plate, docs/performance.md).
  const double cpu_local = process_cpu_seconds() - cpu0;
  s.cpu_max = cpu_local;
  MPI_Allreduce(&cpu_local, &s.cpu_max, 1, MPI_DOUBLE, MPI_MAX, comm_);
  mon.detach();
  return s;
}

RunResult Solver::finish(RunMonitor& mon, const RunOptions& options, Stepping& stepping) {
  RunResult result;
  const long steps = stepper_->step();
  const double time = stepper_->time();
  result.steps = steps;
  result.time = time;
  result.wall_time_s = stepping.wall;
  const double bond_evals = static_cast<double>(domain_->global_bonds()) * // collective
                            static_cast<double>(force_evaluations() - stepping.first_evaluation);
  result.bond_updates_per_s = stepping.wall > 0 ? bond_evals / stepping.wall : 0.0;
  std::exception_ptr& failure = stepping.failure;
  StabilityGuard* guard = mon.guard();
  const bool interrupted = mon.checkpoints() && mon.checkpoints()->stopped();
  if (failure && guard && guard->tripped()) { // keep the evidence, then report
    PetscPopErrorHandler();
    failure = std::make_exception_ptr(StabilityError(guard->message()));
    std::vector<long> diagnostic;
    if (mon.has_fields()) {
      mon.snapshot(steps, time);
      diagnostic.push_back(steps);
      if (guard->has_last_good() && guard->last_good_step() != steps) {
        guard->restore_last_good();
        mon.snapshot(guard->last_good_step(), guard->last_good_time());
        diagnostic.push_back(guard->last_good_step());
      }
      mon.close_fields(diagnostic);
    }
    collectively(comm_, [&] { guard->write_report(options.output_dir, diagnostic); });
  }
  if (mon.has_fields() && !failure && !interrupted) mon.observe(steps, time, false, true, true);
  if (mon.history()) {
    // Rank 0 writes; after a failure the rows already flushed are what the run leaves.
    try {
      collectively(comm_, [&] { mon.history()->flush(); });
    } catch (const CollectiveError&) {
      if (!failure) throw;
    }
  }
  mon.progress(steps, time, true);
  if (failure) std::rethrow_exception(failure);
  if (interrupted) { // the checkpoint holds the state; no final snapshot and no run.json
    result.interrupted = true;
    result.stop_signal = mon.checkpoints()->stop_signal();
    result.checkpoint = mon.checkpoints()->last_checkpoint();
    return result;
  }
  write_run_json_collectively(options.output_dir, result, stepping);
  return result;
}

void Solver::write_run_json(const std::string& dir, const RunResult& result,
                            const Stepping& stepping, long total_bonds) const {
  if (dir.empty() || rank_ != 0) return;
  JsonObject limits;
  for (const auto& [name, l] : time_step_.limits) limits.emplace_back(name, l);
  JsonObject phases;
  for (const auto& [phase, sec] : setup_seconds_) phases.emplace_back(phase, sec);
  JsonObject provenance; // build, command line, date, hosts, library versions (core/provenance)
  for (const auto& [key, value] : provenance_fields())
    provenance.emplace_back(key, std::visit([](const auto& v) { return JsonValue(v); }, value));
  const JsonObject run{
      {"version", ICEPD_VERSION},
      {"scene", scene_.name},
      {"scene_path", scene_.source_path},
      {"ranks", ranks_},
      {"steps", result.steps},
      {"time_s", result.time},
      {"dt", time_step_.dt},
      {"dt_limits", limits},
      {"dt_governing_term", time_step_.governing},
      {"energy_balance_error", ledger_->max_balance_error},
      {"integrator", scene_.time.integrator == Integrator::SymplecticEuler ? "symplectic_euler"
                                                                           : "velocity_verlet"},
      {"points", domain_->n_global},
      {"bonds", total_bonds},
      {"force_evaluations", force_evaluations() - stepping.first_evaluation},
      {"wall_time_s", stepping.wall},
      {"cpu_time_s", stepping.cpu_max},
      {"bond_updates_per_s", result.bond_updates_per_s},
      {"partition_imbalance", partition_stats_.imbalance},
      {"partition_edge_cut", partition_stats_.edge_cut},
      {"setup_s", phases},
      {"provenance", provenance},
  };
  write_text_file_atomic((std::filesystem::path(dir) / "run.json").string(),
                         to_json(JsonValue(run)));
}

void Solver::write_run_json_collectively(const std::string& dir, const RunResult& result,
                                         const Stepping& stepping) const {
  const long total_bonds = domain_->global_bonds(); // collective, outside the agreed part
  collectively(comm_, [&] { write_run_json(dir, result, stepping, total_bonds); });
}

} // namespace icepd
