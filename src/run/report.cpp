// `icepd check`: the Plan and the numbers it prints, and the run-time estimate from a few
// measured steps.
#include "icepd/core/petsc_check.hpp"
#include "icepd/run/monitor.hpp"
#include "icepd/run/solver.hpp"
#include "icepd/run/stability.hpp"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <limits>
#include <ostream>
#include <sstream>

namespace icepd {

void Solver::report(std::ostream& out) const {
  const long bonds = domain_->global_bonds();
  long fam_min_local = std::numeric_limits<long>::max(), fam_max_local = 0;
  for (long i = 0; i < domain_->n_owned; ++i) {
    if (scene_.bodies[domain_->body[i]].rigid) continue;
    const long f = domain_->bond_offset[i + 1] - domain_->bond_offset[i];
    fam_min_local = std::min(fam_min_local, f);
    fam_max_local = std::max(fam_max_local, f);
  }
  long fam_min = 0, fam_max = 0, ghosts = 0, ghost_max = 0;
  MPI_Allreduce(&fam_min_local, &fam_min, 1, MPI_LONG, MPI_MIN, comm_);
  MPI_Allreduce(&fam_max_local, &fam_max, 1, MPI_LONG, MPI_MAX, comm_);
  MPI_Allreduce(&domain_->n_ghost, &ghosts, 1, MPI_LONG, MPI_SUM, comm_);
  MPI_Allreduce(&domain_->n_ghost, &ghost_max, 1, MPI_LONG, MPI_MAX, comm_);
  // Memory of this rank's state (owned points, its bonds, its terms' arrays): total and largest.
  const double per_point = 8.0 * (3 + 6 + 3 + 3) + 8 + 4 + 8; // x, u, v, force, ghosted u, ...
  const double per_bond = domain_->bytes_per_bond();          // this rank's (classed lengths: 6)
  double mem_local = per_point * static_cast<double>(domain_->n_owned) +
                     per_bond * static_cast<double>(domain_->bond_offset[domain_->n_owned]);
  for (const auto& t : terms_) mem_local += t->memory_bytes();
  double mem_total = 0.0, mem_max = 0.0;
  MPI_Allreduce(&mem_local, &mem_total, 1, MPI_DOUBLE, MPI_SUM, comm_);
  MPI_Allreduce(&mem_local, &mem_max, 1, MPI_DOUBLE, MPI_MAX, comm_);
  long deformable = 0;
  for (long p = 0; p < cloud_.size; ++p) deformable += scene_.bodies[cloud_.body[p]].rigid ? 0 : 1;
  if (rank_ != 0) return;
  out << "scene        " << scene_.name << " (" << scene_.source_path << ")\n";
  out << "points       " << cloud_.size << " (" << deformable << " deformable)\n";
  for (std::size_t b = 0; b < scene_.bodies.size(); ++b)
    out << "  body " << scene_.bodies[b].name << ": "
        << cloud_.body_first[b + 1] - cloud_.body_first[b] << " points"
        << (scene_.bodies[b].rigid ? " (rigid)" : "") << "\n";
  out << "bonds        " << bonds << " (family size min " << fam_min << ", mean "
      << std::setprecision(4)
      << (deformable > 0 ? static_cast<double>(bonds) / static_cast<double>(deformable) : 0.0)
      << ", max " << fam_max << ")\n";
  out << "horizon      " << scene_.horizon() << " m (" << scene_.horizon_factor << " dx)\n";
  if (scene_.jitter > 0.0)
    out << "jitter       every point moved off its lattice site by up to " << scene_.jitter
        << " dx / 2 per axis (lattice.seed " << scene_.jitter_seed << ")\n";
  out << "ranks        " << ranks_ << ", partition "
      << (partition_stats_.method == PartitionMethod::Points ? "METIS on the bond graph"
                                                             : "METIS on the cell graph")
      << ", imbalance " << partition_stats_.imbalance << ", cut " << partition_stats_.edge_cut
      << ", ghosts " << ghosts << " (max " << ghost_max << " per rank)\n";
  out << "plan         (terms evaluated every step; equation numbers are those of Liu, Wang & "
         "Lu, \"Peridynamic simulation of brittle-ice crushed by a vertical structure\")\n";
  for (const auto& t : terms_) out << "  - " << t->describe() << "\n";
  bool any_bc = false;
  for (int p : state_->prescribed_of()) any_bc = any_bc || p >= 0;
  out << "  - prescribed motion: " << state_->prescribed().size() << " groups"
      << (any_bc ? "" : " (none on rank 0)") << "\n";
  bool failure = false;
  for (const Material& m : scene_.materials)
    failure = failure || m.failure.kind != FailureKind::None;
  if (!scene_.contact.enabled || !failure) // what this scene does not pay for
    out << "  left out: " << (scene_.contact.enabled ? "" : "the contact pass")
        << (!scene_.contact.enabled && !failure ? ", " : "")
        << (failure ? "" : "bond breaking (no material has a failure model)") << "\n";
  out << "dt limits   ";
  for (const auto& [name, l] : time_step_.limits) out << " " << name << " = " << l << " s;";
  out << "\n";
  out << "dt           " << time_step_.dt << " s (" << (scene_.time.dt_auto ? "auto" : "explicit")
      << ", governing term " << time_step_.governing << ")\n";
  out << "steps        " << time_step_.planned_steps
      << " (t_end = " << time_step_.dt * static_cast<double>(time_step_.planned_steps)
      << " s), integrator "
      << (scene_.time.integrator == Integrator::SymplecticEuler ? "symplectic Euler"
                                                                : "velocity Verlet")
      << "\n";
  out << "set-up      ";
  for (const auto& [phase, sec] : setup_seconds_) out << " " << phase << " " << sec << " s;";
  out << "\n";
  out << "memory       state ~" << std::setprecision(3) << mem_total / 1048576.0
      << " MiB in total over " << ranks_ << (ranks_ == 1 ? " rank" : " ranks") << ", ~"
      << mem_max / 1048576.0 << " MiB on the largest rank (" << per_point << " B/point, "
      << per_bond << " B/bond on rank 0, and the terms' arrays); plus the point cloud every rank "
      << "holds in full: " << cloud_.bytes() / 1048576.0 << " MiB per rank\n";
}

StepTiming Solver::measure_steps(double target_seconds, long max_steps) {
  StepTiming timing;
  if (time_step_.planned_steps <= 0) {
    timing.failure = "the scene plans 0 steps";
    return timing;
  }
  timing.remaining_steps = time_step_.planned_steps - stepper_->step();
  if (timing.remaining_steps <= 0) {
    timing.failure = "the checkpoint is at step " + std::to_string(stepper_->step()) +
                     ", the scene's last planned step: no step left";
    return timing;
  }
  // The run's per-step monitor without outputs or progress lines: the guard's check is part
  // of what every step of a run costs.
  RunMonitor mon(monitor_target(), true);
  mon.set_guard(make_guard());
  mon.attach();
  // The cost of a step does not depend on -ts_max_time; only check steps past it.
  petsc_check(TSSetMaxTime(stepper_->ts(), 1e300), "TSSetMaxTime");
  const auto step_number = [this] { return stepper_->step(); };
  try {
    advance(1); // warm-up: first touch of the work arrays, caches, the contact pass's cells
    MPI_Barrier(comm_);
    const double t0 = MPI_Wtime();
    double elapsed = 0.0; // the slowest rank's, so every rank takes the same decisions
    while (timing.steps < max_steps && elapsed < target_seconds) {
      // One step first, then the rest in one batch sized from it: few TSSolve entries.
      long batch = 1;
      if (timing.steps > 0) {
        const double per_step = elapsed / static_cast<double>(timing.steps);
        const double wanted = std::ceil((target_seconds - elapsed) / std::max(per_step, 1e-9));
        batch = std::clamp(static_cast<long>(std::min(wanted, 1e9)), 1L, max_steps - timing.steps);
      }
      const long before = step_number();
      advance(batch);
      const long taken = step_number() - before;
      const double local = MPI_Wtime() - t0;
      MPI_Allreduce(&local, &elapsed, 1, MPI_DOUBLE, MPI_MAX, comm_);
      timing.steps += taken;
      if (taken < batch) break; // TSSolve stopped early: time what was taken
    }
    if (timing.steps > 0)
      timing.seconds_per_step = elapsed / static_cast<double>(timing.steps);
    else
      timing.failure = "the time stepper took no step";
  } catch (...) {
    mon.detach();
    if (!mon.guard()->tripped()) throw;
    PetscPopErrorHandler(); // pushed by monitor_cb on the way out of TSSolve
    timing = StepTiming{};
    timing.failure = "a step failed: " + mon.guard()->message();
    return timing;
  }
  mon.detach();
  return timing;
}

void Solver::report_estimate(std::ostream& out, const StepTiming& timing) const {
  if (rank_ != 0) return;
  if (!timing.failure.empty()) {
    out << "estimate     not measured: " << timing.failure << "\n";
    return;
  }
  const double total = timing.seconds_per_step * static_cast<double>(timing.remaining_steps);
  std::ostringstream per_step;
  per_step << std::setprecision(3);
  if (timing.seconds_per_step < 0.9995)
    per_step << 1e3 * timing.seconds_per_step << " ms/step";
  else
    per_step << timing.seconds_per_step << " s/step";
  // What a run pays besides the steps, stated rather than guessed.
  const auto every = [](long n) {
    return n == 1 ? std::string("every step") : "every " + std::to_string(n) + " steps";
  };
  std::string excluded = "set-up";
  excluded += ", history output " + every(scene_.output.history_every);
  if (scene_.output.fields_every > 0)
    excluded += ", field output " + every(scene_.output.fields_every);
  else
    excluded += ", the final field output";
  if (scene_.checkpoint.every_steps > 0 || scene_.checkpoint.every_minutes > 0)
    excluded += ", checkpoints";
  out << "estimate     ~" << format_duration(total) << " wall on " << ranks_
      << " rank(s) (measured " << per_step.str() << " over " << timing.steps
      << " steps; not included: " << excluded << ")\n";
}

} // namespace icepd
