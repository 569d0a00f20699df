#include "icepd/run/solver.hpp"

#include "icepd/core/petsc_check.hpp"
#include "icepd/core/timing.hpp"
#include "icepd/core/version.hpp"
#include "icepd/io/io.hpp"
#include "icepd/models/contact.hpp"
#include "icepd/models/correspondence.hpp"
#include "icepd/run/checkpoint.hpp"
#include "icepd/run/stability.hpp"

#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <functional>
#include <iomanip>
#include <limits>
#include <ostream>
#include <sstream>
#include <stdexcept>

namespace icepd {

namespace {

// PETSc calls these from C; exceptions are parked in the context and rethrown after TSSolve.
struct CallbackContext {
  Solver* solver = nullptr;
  std::exception_ptr error;
};

// The momentum RHS for both callbacks; velocity null = the TS solution's.
PetscErrorCode acceleration(CallbackContext* c, PetscReal t, Vec q, Vec accel, Vec velocity) {
  try {
    c->solver->compute_acceleration(t, q, accel, false, velocity);
  } catch (...) {
    c->error = std::current_exception();
    return PETSC_ERR_USER;
  }
  return 0;
}

PetscErrorCode rhs_momentum(TS, PetscReal t, Vec q, Vec accel, void* ctx) {
  return acceleration(static_cast<CallbackContext*>(ctx), t, q, accel, nullptr);
}

PetscErrorCode rhs_position(TS, PetscReal, Vec p, Vec qdot, void*) {
  return VecCopy(p, qdot);
}

// Whole-system RHS [u' ; v'] = [v ; a(u)], so any -ts_type (rk, ssp, ...) also works.
struct FullRhsContext {
  CallbackContext* cb = nullptr;
  IS is_u = nullptr, is_v = nullptr;
};

PetscErrorCode rhs_full(TS, PetscReal t, Vec X, Vec F, void* ctx) {
  auto* c = static_cast<FullRhsContext*>(ctx);
  Vec xu, xv, fu, fv;
  PetscCall(VecGetSubVector(X, c->is_u, &xu));
  PetscCall(VecGetSubVector(X, c->is_v, &xv));
  PetscCall(VecGetSubVector(F, c->is_u, &fu));
  PetscCall(VecGetSubVector(F, c->is_v, &fv));
  PetscCall(VecCopy(xv, fu));
  const PetscErrorCode err = acceleration(c->cb, t, xu, fv, xv);
  PetscCall(VecRestoreSubVector(X, c->is_u, &xu));
  PetscCall(VecRestoreSubVector(X, c->is_v, &xv));
  PetscCall(VecRestoreSubVector(F, c->is_u, &fu));
  PetscCall(VecRestoreSubVector(F, c->is_v, &fv));
  return err;
}

std::string seconds(double s) {
  std::ostringstream o;
  if (!std::isfinite(s))
    o << "-";
  else if (s < 120)
    o << std::fixed << std::setprecision(1) << s << " s";
  else if (s < 7200)
    o << std::fixed << std::setprecision(1) << s / 60 << " min";
  else
    o << std::fixed << std::setprecision(2) << s / 3600 << " h";
  return o.str();
}

} // namespace

Solver::Solver(MPI_Comm comm, const Scene& scene) : comm_(comm), scene_(scene) {
  MPI_Comm_rank(comm_, &rank_);
  MPI_Comm_size(comm_, &ranks_);
  double mark = MPI_Wtime();
  const auto lap = [&](const char* phase) {
    const double now = MPI_Wtime();
    setup_seconds_.emplace_back(phase, now - mark);
    mark = now;
  };
  cloud_ = discretize(scene_);
  lap("discretize");
  const std::vector<int> owner = partition_points(comm_, scene_, cloud_, &partition_stats_);
  lap("partition");
  std::vector<long> extra;
  if (scene_.contact.enabled)
    for (long p = 0; p < cloud_.size; ++p)
      if (scene_.bodies[cloud_.body[p]].rigid) extra.push_back(p);
  domain_ = std::make_unique<Domain>(comm_, scene_, cloud_, owner, extra);
  lap("families and ghosts");

  // Prescribed velocities: rigid bodies, then boundary regions in scene order (later wins).
  const long n = domain_->n_owned;
  PrescribedMotion motion = select_prescribed(scene_, cloud_, *domain_);
  prescribed_of_ = std::move(motion.of_point);
  prescribed_ = std::move(motion.groups);
  density_.assign(static_cast<std::size_t>(n), 0.0);
  for (long i = 0; i < n; ++i) {
    const Body& b = scene_.bodies[domain_->body[i]];
    if (!b.rigid) density_[i] = scene_.material_of(b).density;
  }
  force_.assign(static_cast<std::size_t>(3 * n), 0.0);
  build_terms();
  ledger_ = std::make_unique<EnergyLedger>(scene_, *domain_, prescribed_of_, density_);
  choose_dt();
  setup_ts();
  set_initial_state();
  lap("terms and time stepper");
}

Solver::~Solver() {
  restore_state();
  TSDestroy(&ts_);
  ISDestroy(&is_u_);
  ISDestroy(&is_v_);
  VecDestroy(&sampled_u_);
  VecDestroy(&X_);
}

void Solver::build_terms() {
  for (std::size_t m = 0; m < scene_.materials.size(); ++m) {
    bool used = false;
    for (const Body& b : scene_.bodies)
      used = used || (!b.rigid && b.material == scene_.materials[m].name);
    if (used) terms_.push_back(make_material_term(scene_, *domain_, m));
  }
  if (scene_.contact.enabled) {
    terms_.push_back(std::make_unique<ContactTerm>(scene_, *domain_));
    for (std::size_t b = 0; b < scene_.bodies.size(); ++b)
      if (scene_.bodies[b].rigid) terms_.push_back(std::make_unique<RigidMotionLimit>(scene_, b));
  }
}

void Solver::choose_dt() {
  double limit = std::numeric_limits<double>::infinity();
  for (const auto& t : terms_) {
    const double l = t->stable_dt();
    dt_limits_[t->name()] = l;
    if (l < limit) {
      limit = l;
      dt_governing_ = t->name();
    }
  }
  const TimeSettings& ts = scene_.time;
  if (ts.dt_auto) {
    if (!std::isfinite(limit)) {
      // The usual cause: a correspondence body with every shape tensor singular (one layer of
      // points), whose term skips its unsupported points and so sets no limit. Say so.
      std::string reason = "no active term sets a stable limit";
      for (const auto& t : terms_)
        if (const auto* c = dynamic_cast<const CorrespondenceTerm*>(t.get())) {
          long points_local = static_cast<long>(c->rows().size()), points = 0;
          MPI_Allreduce(&points_local, &points, 1, MPI_LONG, MPI_SUM, comm_);
          if (points > 0 && c->unsupported_points() == points)
            reason = "every one of the " + std::to_string(points) + " points of '" + t->name() +
                     "' is unsupported (singular shape tensor K: its family is flat, e.g. a "
                     "plate one layer thick), so that term sets no stable limit and no other "
                     "term does";
        }
      scene_.fail("time.dt", "expected an explicit dt: " + reason);
    }
    dt_ = ts.safety_factor * limit;
  } else {
    dt_ = ts.dt;
    if (dt_ > limit && !ts.allow_unstable_dt) {
      std::ostringstream msg;
      msg << "expected dt <= the stable limit " << std::setprecision(4) << limit << " s set by '"
          << dt_governing_ << "', found " << dt_
          << " s; lower dt, use 'auto', or set time.allow_unstable_dt: true to run it anyway";
      scene_.fail("time.dt", msg.str());
    }
    if (dt_ > limit && rank_ == 0)
      std::fprintf(stderr,
                   "icepd: warning: dt %.4g s exceeds the stable limit %.4g s (%s); "
                   "running anyway (time.allow_unstable_dt)\n",
                   dt_, limit, dt_governing_.c_str());
  }
  long steps = ts.steps;
  if (ts.end_time > 0) {
    const long by_time = static_cast<long>(std::ceil(ts.end_time / dt_ - 1e-9));
    steps = steps > 0 ? std::min(steps, by_time) : by_time;
  }
  planned_steps_ = steps;
}

void Solver::setup_ts() {
  const long n = domain_->n_owned;
  petsc_check(VecCreateMPI(comm_, static_cast<PetscInt>(6 * n), PETSC_DECIDE, &X_), "VecCreateMPI");
  const PetscInt first = static_cast<PetscInt>(6 * domain_->petsc_first);
  petsc_check(ISCreateStride(comm_, static_cast<PetscInt>(3 * n), first, 1, &is_u_),
              "ISCreateStride");
  petsc_check(ISCreateStride(comm_, static_cast<PetscInt>(3 * n),
                             first + static_cast<PetscInt>(3 * n), 1, &is_v_),
              "ISCreateStride");
  u_ghost_ = std::make_unique<GhostField>(*domain_, 3);

  auto* cb = new CallbackContext{this, nullptr};
  auto* full = new FullRhsContext{cb, is_u_, is_v_};
  petsc_check(TSCreate(comm_, &ts_), "TSCreate");
  petsc_check(TSSetType(ts_, TSBASICSYMPLECTIC), "TSSetType");
  petsc_check(TSBasicSymplecticSetType(ts_, scene_.time.integrator == Integrator::SymplecticEuler
                                                ? TSBASICSYMPLECTICSIEULER
                                                : TSBASICSYMPLECTICVELVERLET),
              "TSBasicSymplecticSetType");
  petsc_check(TSRHSSplitSetIS(ts_, "position", is_u_), "TSRHSSplitSetIS");
  petsc_check(TSRHSSplitSetIS(ts_, "momentum", is_v_), "TSRHSSplitSetIS");
  petsc_check(TSRHSSplitSetRHSFunction(ts_, "position", nullptr, rhs_position, cb),
              "TSRHSSplitSetRHSFunction");
  petsc_check(TSRHSSplitSetRHSFunction(ts_, "momentum", nullptr, rhs_momentum, cb),
              "TSRHSSplitSetRHSFunction");
  petsc_check(TSSetRHSFunction(ts_, nullptr, rhs_full, full), "TSSetRHSFunction");
  // Contexts live as long as the TS: attach them so PETSc frees nothing we still use.
  PetscContainer holder;
  petsc_check(PetscContainerCreate(comm_, &holder), "PetscContainerCreate");
  petsc_check(PetscContainerSetPointer(holder, cb), "PetscContainerSetPointer");
  petsc_check(PetscContainerSetUserDestroy(holder,
                                           [](void* p) -> PetscErrorCode {
                                             delete static_cast<CallbackContext*>(p);
                                             return 0;
                                           }),
              "PetscContainerSetUserDestroy");
  petsc_check(PetscObjectCompose(reinterpret_cast<PetscObject>(ts_), "icepd_cb",
                                 reinterpret_cast<PetscObject>(holder)),
              "PetscObjectCompose");
  PetscContainerDestroy(&holder);
  PetscContainer holder2;
  petsc_check(PetscContainerCreate(comm_, &holder2), "PetscContainerCreate");
  petsc_check(PetscContainerSetPointer(holder2, full), "PetscContainerSetPointer");
  petsc_check(PetscContainerSetUserDestroy(holder2,
                                           [](void* p) -> PetscErrorCode {
                                             delete static_cast<FullRhsContext*>(p);
                                             return 0;
                                           }),
              "PetscContainerSetUserDestroy");
  petsc_check(PetscObjectCompose(reinterpret_cast<PetscObject>(ts_), "icepd_full",
                                 reinterpret_cast<PetscObject>(holder2)),
              "PetscObjectCompose");
  PetscContainerDestroy(&holder2);

  petsc_check(TSSetTimeStep(ts_, dt_), "TSSetTimeStep");
  petsc_check(TSSetMaxSteps(ts_, static_cast<PetscInt>(planned_steps_)), "TSSetMaxSteps");
  petsc_check(TSSetMaxTime(ts_, 1e300), "TSSetMaxTime");
  petsc_check(TSSetExactFinalTime(ts_, TS_EXACTFINALTIME_STEPOVER), "TSSetExactFinalTime");
  TSAdapt adapt;
  petsc_check(TSGetAdapt(ts_, &adapt), "TSGetAdapt");
  petsc_check(TSAdaptSetType(adapt, TSADAPTNONE), "TSAdaptSetType");
  petsc_check(TSSetFromOptions(ts_), "TSSetFromOptions");
  petsc_check(TSSetSolution(ts_, X_), "TSSetSolution");
  petsc_check(TSSetUp(ts_), "TSSetUp");
  PetscReal dt_opt = dt_;
  petsc_check(TSGetTimeStep(ts_, &dt_opt), "TSGetTimeStep");
  if (dt_opt != dt_) enforce_dt_limit(scene_, dt_opt, dt_limits_, "-ts_dt", rank_);
  dt_ = dt_opt; // -ts_dt may have changed it
  PetscInt max_steps = 0;
  petsc_check(TSGetMaxSteps(ts_, &max_steps), "TSGetMaxSteps");
  planned_steps_ = max_steps;
}

void Solver::set_initial_state() {
  PetscScalar* a = nullptr;
  petsc_check(VecGetArray(X_, &a), "VecGetArray");
  const long n = domain_->n_owned;
  double* u = a;
  double* v = a + 3 * n;
  for (long i = 0; i < n; ++i) {
    const Body& b = scene_.bodies[domain_->body[i]];
    for (int c = 0; c < 3; ++c) {
      u[3 * i + c] = 0.0;
      v[3 * i + c] = b.rigid ? 0.0 : b.initial_velocity[c];
    }
    if (prescribed_of_[i] >= 0) {
      const Prescribed& p = prescribed_[prescribed_of_[i]];
      for (int c = 0; c < 3; ++c) v[3 * i + c] = p.ramp_time > 0 ? 0.0 : p.velocity[c];
    }
  }
  petsc_check(VecRestoreArray(X_, &a), "VecRestoreArray");
}

void Solver::compute_acceleration(double time, Vec q, Vec accel, bool want_energy, Vec velocity) {
  if (pending_sample_ && !at_sampled_state(q)) finish_sample();
  const bool completes_sample = static_cast<bool>(pending_sample_);
  evaluate(time, q, accel, want_energy || completes_sample, velocity);
  if (completes_sample) {
    const std::function<void()> complete = std::move(pending_sample_);
    pending_sample_ = nullptr;
    complete();
  }
}

void Solver::defer_sample(double time, std::function<void()> complete) {
  finish_sample(); // at most one waits
  Vec u;
  petsc_check(VecGetSubVector(X_, is_u_, &u), "VecGetSubVector");
  if (!sampled_u_) petsc_check(VecDuplicate(u, &sampled_u_), "VecDuplicate");
  petsc_check(VecCopy(u, sampled_u_), "VecCopy");
  petsc_check(VecRestoreSubVector(X_, is_u_, &u), "VecRestoreSubVector");
  sampled_time_ = time;
  pending_sample_ = std::move(complete);
}

bool Solver::at_sampled_state(Vec q) const {
  const PetscScalar *a = nullptr, *b = nullptr;
  PetscInt na = 0, nb = 0;
  petsc_check(VecGetLocalSize(q, &na), "VecGetLocalSize");
  petsc_check(VecGetLocalSize(sampled_u_, &nb), "VecGetLocalSize");
  int same = na == nb ? 1 : 0;
  if (same) {
    petsc_check(VecGetArrayRead(q, &a), "VecGetArrayRead");
    petsc_check(VecGetArrayRead(sampled_u_, &b), "VecGetArrayRead");
    // Bitwise: the evaluation must be of the very state the sample read.
    same = std::memcmp(a, b, sizeof(PetscScalar) * static_cast<std::size_t>(na)) == 0 ? 1 : 0;
    petsc_check(VecRestoreArrayRead(sampled_u_, &b), "VecRestoreArrayRead");
    petsc_check(VecRestoreArrayRead(q, &a), "VecRestoreArrayRead");
  }
  int all = 0;
  MPI_Allreduce(&same, &all, 1, MPI_INT, MPI_MIN, comm_); // every rank takes the same path
  return all == 1;
}

void Solver::evaluate_diagnostic(double time, Vec u) {
  Vec scratch;
  petsc_check(VecDuplicate(u, &scratch), "VecDuplicate");
  evaluate(time, u, scratch, true);
  --force_evaluations; // a diagnostic evaluation, not a step's
  petsc_check(VecDestroy(&scratch), "VecDestroy");
}

void Solver::finish_sample() {
  if (!pending_sample_) return;
  // The TS solution's velocity is still the sampled one: symplectic schemes drift u first.
  evaluate_diagnostic(sampled_time_, sampled_u_);
  const std::function<void()> complete = std::move(pending_sample_);
  pending_sample_ = nullptr;
  complete();
}

void Solver::evaluate(double time, Vec q, Vec accel, bool want_energy, Vec velocity) {
  petsc_check(VecCopy(q, u_ghost_->vec()), "VecCopy");
  u_ghost_->exchange();
  const double* u = u_ghost_->data();
  std::fill(force_.begin(), force_.end(), 0.0);
  // Velocity: the given one, or the [u | v] solution's second half (a view the TS updates in
  // place).
  const PetscScalar* vel = nullptr;
  const PetscScalar* sol = nullptr;
  if (velocity)
    petsc_check(VecGetArrayRead(velocity, &vel), "VecGetArrayRead");
  else {
    petsc_check(VecGetArrayRead(X_, &sol), "VecGetArrayRead");
    vel = sol + 3 * domain_->n_owned;
  }
  ForceInput in;
  in.time = time;
  in.u = u;
  in.v = vel;
  in.force = force_.data();
  in.want_energy = want_energy;
  for (auto& t : terms_) t->add_forces(in);
  ledger_->on_force_evaluation(u, force_.data(), terms_);
  if (velocity)
    petsc_check(VecRestoreArrayRead(velocity, &vel), "VecRestoreArrayRead");
  else
    petsc_check(VecRestoreArrayRead(X_, &sol), "VecRestoreArrayRead");
  ++force_evaluations;
  last_energy = in.energy;

  PetscScalar* a = nullptr;
  petsc_check(VecGetArray(accel, &a), "VecGetArray");
  const long n = domain_->n_owned;
  for (long i = 0; i < n; ++i) {
    const int p = prescribed_of_[i];
    if (p < 0) {
      const double inv_rho = 1.0 / density_[i];
      for (int c = 0; c < 3; ++c) a[3 * i + c] = force_[3 * i + c] * inv_rho;
    } else {
      const Prescribed& pr = prescribed_[p];
      const bool ramping = pr.ramp_time > 0 && time < pr.ramp_time;
      for (int c = 0; c < 3; ++c) a[3 * i + c] = ramping ? pr.velocity[c] / pr.ramp_time : 0.0;
    }
  }
  petsc_check(VecRestoreArray(accel, &a), "VecRestoreArray");
}

const double* Solver::displacement() const {
  if (!u_array_) {
    petsc_check(VecGetSubVector(X_, is_u_, &u_view_), "VecGetSubVector");
    petsc_check(VecGetArrayRead(u_view_, &u_array_), "VecGetArrayRead");
  }
  return u_array_;
}

const double* Solver::velocity() const {
  if (!v_array_) {
    petsc_check(VecGetSubVector(X_, is_v_, &v_view_), "VecGetSubVector");
    petsc_check(VecGetArrayRead(v_view_, &v_array_), "VecGetArrayRead");
  }
  return v_array_;
}

void Solver::restore_state() const {
  if (u_array_) {
    VecRestoreArrayRead(u_view_, &u_array_);
    VecRestoreSubVector(X_, is_u_, &u_view_);
    u_array_ = nullptr;
  }
  if (v_array_) {
    VecRestoreArrayRead(v_view_, &v_array_);
    VecRestoreSubVector(X_, is_v_, &v_view_);
    v_array_ = nullptr;
  }
}

double Solver::kinetic_energy() const {
  const double* v = velocity();
  double local = 0.0;
  for (long i = 0; i < domain_->n_owned; ++i) {
    if (scene_.bodies[domain_->body[i]].rigid) continue;
    const double* vi = v + 3 * i;
    local +=
        0.5 * density_[i] * domain_->volume[i] * (vi[0] * vi[0] + vi[1] * vi[1] + vi[2] * vi[2]);
  }
  restore_state();
  double total = 0.0;
  MPI_Allreduce(&local, &total, 1, MPI_DOUBLE, MPI_SUM, comm_);
  return total;
}

double Solver::strain_energy() {
  Vec q;
  petsc_check(VecGetSubVector(X_, is_u_, &q), "VecGetSubVector");
  double t = 0.0;
  petsc_check(TSGetTime(ts_, &t), "TSGetTime");
  evaluate_diagnostic(t, q);
  petsc_check(VecRestoreSubVector(X_, is_u_, &q), "VecRestoreSubVector");
  double total = 0.0;
  MPI_Allreduce(&last_energy, &total, 1, MPI_DOUBLE, MPI_SUM, comm_);
  return total;
}

std::vector<double> Solver::body_forces() const {
  std::vector<double> local(3 * scene_.bodies.size(), 0.0), total(local.size(), 0.0);
  for (const auto& t : terms_) t->add_body_forces(local);
  MPI_Allreduce(local.data(), total.data(), static_cast<int>(local.size()), MPI_DOUBLE, MPI_SUM,
                comm_);
  return total;
}

void Solver::local_field(const std::string& name, std::vector<double>& values) const {
  const long n = domain_->n_owned;
  if (name == "displacement" || name == "velocity") {
    const double* src = name == "displacement" ? displacement() : velocity();
    values.assign(src, src + 3 * n);
    restore_state();
  } else if (name == "damage") {
    domain_->damage(values);
  } else if (name == "body") {
    values.resize(static_cast<std::size_t>(n));
    for (long i = 0; i < n; ++i) values[i] = domain_->body[i];
  } else {
    for (const auto& t : terms_)
      if (t->provides_field(name)) {
        t->point_field(name, values);
        return;
      }
    values.assign(static_cast<std::size_t>(n), 0.0); // no active term has it: zero field
  }
}

std::vector<double> Solver::gather_natural(const std::string& field) {
  std::vector<double> values;
  local_field(field, values);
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

void Solver::advance(long n) {
  PetscInt step = 0;
  petsc_check(TSGetStepNumber(ts_, &step), "TSGetStepNumber");
  petsc_check(TSSetMaxSteps(ts_, step + static_cast<PetscInt>(n)), "TSSetMaxSteps");
  auto* holder = static_cast<PetscContainer>(nullptr);
  petsc_check(PetscObjectQuery(reinterpret_cast<PetscObject>(ts_), "icepd_cb",
                               reinterpret_cast<PetscObject*>(&holder)),
              "PetscObjectQuery");
  void* cbp = nullptr;
  petsc_check(PetscContainerGetPointer(holder, &cbp), "PetscContainerGetPointer");
  auto* cb = static_cast<CallbackContext*>(cbp);
  const PetscErrorCode err = TSSolve(ts_, X_);
  if (cb->error) {
    std::exception_ptr e = cb->error;
    cb->error = nullptr;
    std::rethrow_exception(e);
  }
  petsc_check(err, "TSSolve");
}

// ---------------------------------------------------------------------------------------
// Run: monitor (history, fields, progress) around TSSolve.

struct RunMonitor {
  Solver* s = nullptr;
  std::unique_ptr<HistoryWriter> history;
  std::unique_ptr<FieldWriter> fields;
  std::unique_ptr<CheckpointSchedule> checkpoints; // after history: holds a pointer to it
  std::vector<long> rigid_bodies;
  std::vector<double> rigid_centroid;   // 3 per rigid body, reference
  const ContactTerm* contact = nullptr; // adds history columns contact_energy, rigid_body_work
  std::vector<const CorrespondenceTerm*> correspondence; // adds history column unsupported_points
  std::unique_ptr<StabilityGuard> guard; // src/run/stability.cpp: NaN, step length, runaway energy
  double start_wall = 0.0, last_progress = 0.0;
  long first_step = 0;
  bool quiet = false;

  struct SampleAtState { // a history row's values read at its step
    double time = 0.0, kinetic = 0.0, prescribed_kinetic_local = 0.0;
    long step = 0;
    std::vector<double> rigid_sums; // 4 per rigid body: sum of u (3), points
  };
  struct SnapshotAtState { // a field snapshot's state fields (u, v) read at its step
    double time = 0.0;
    long step = 0;
    std::vector<std::vector<double>> state_fields; // natural order, as listed in output.fields
  };
  // A history sample and/or field snapshot after a step (Solver::defer_sample).
  // final: the run's last output, completed now (no step follows).
  void observe(long step, double time, bool sample_due, bool snapshot_due, bool final = false);
  long evaluated_step = -1; // the step whose state observe() last evaluated itself
  SampleAtState read_sample(long step, double time);
  void complete(const SampleAtState& at); // after an evaluation at that state with energies
  SnapshotAtState read_snapshot(long step, double time);
  void write_snapshot(const SnapshotAtState& shot); // after that evaluation (stress, damage)
  void snapshot(long step, double time);            // now, from the last evaluation
  void progress(long step, double time, bool force);
};

namespace {

PetscErrorCode monitor_cb(TS, PetscInt step, PetscReal time, Vec, void* ctx) {
  auto* m = static_cast<RunMonitor*>(ctx);
  try {
    if (m->guard) m->guard->check(step, time);
    const OutputSettings& o = m->s->scene().output;
    m->observe(step, time, m->history && step % o.history_every == 0,
               m->fields && o.fields_every > 0 && step % o.fields_every == 0 && step > 0);
    m->progress(step, time, false);
  } catch (const StabilityError&) {
    // The guard keeps the message; run() writes diagnostics and reports it. No PETSc error
    // trace on the way out of TSSolve (popped in run()).
    PetscPushErrorHandler(PetscReturnErrorHandler, nullptr);
    return PETSC_ERR_USER;
  } catch (const std::exception& e) {
    PetscPrintf(PETSC_COMM_SELF, "icepd: monitor failed: %s\n", e.what());
    return PETSC_ERR_LIB;
  }
  return 0;
}

} // namespace

void RunMonitor::observe(long step, double time, bool sample_due, bool snapshot_due, bool final) {
  if (!sample_due && !snapshot_due) return;
  // What the outputs read from the state after this step now; the rest (energies, broken
  // bonds, contact, body forces, stress) from a force evaluation at this state: the next
  // step's first one if it is at this state (symplectic Euler, RK), else one of its own.
  SampleAtState at;
  if (sample_due) at = read_sample(step, time);
  SnapshotAtState shot;
  if (snapshot_due) shot = read_snapshot(step, time);
  PetscInt max_steps = 0;
  TSGetMaxSteps(s->ts_, &max_steps);
  auto complete_all = [this, sample_due, snapshot_due, at = std::move(at), shot = std::move(shot)] {
    if (sample_due) complete(at);
    if (snapshot_due) write_snapshot(shot);
  };
  if (!final && step < max_steps) {
    s->defer_sample(time, std::move(complete_all));
  } else {
    if (evaluated_step != step) s->strain_energy(); // an evaluation of its own
    evaluated_step = step;
    complete_all();
  }
}

RunMonitor::SampleAtState RunMonitor::read_sample(long step, double time) {
  Domain& d = s->domain();
  SampleAtState at;
  at.time = time;
  at.step = step;
  at.kinetic = s->kinetic_energy();
  at.prescribed_kinetic_local = s->ledger_->local_prescribed_kinetic(s->velocity());
  s->restore_state();
  // Rigid body displacement: all its points move together; average the owners' values.
  std::vector<double> sum(4 * rigid_bodies.size(), 0.0);
  at.rigid_sums.assign(sum.size(), 0.0);
  const double* u = s->displacement();
  for (long i = 0; i < d.n_owned; ++i)
    for (std::size_t r = 0; r < rigid_bodies.size(); ++r)
      if (d.body[i] == rigid_bodies[r]) {
        for (int c = 0; c < 3; ++c) sum[4 * r + c] += u[3 * i + c];
        sum[4 * r + 3] += 1.0;
      }
  s->restore_state();
  MPI_Allreduce(sum.data(), at.rigid_sums.data(), static_cast<int>(sum.size()), MPI_DOUBLE, MPI_SUM,
                d.comm);
  return at;
}

void RunMonitor::complete(const SampleAtState& at) {
  Domain& d = s->domain();
  std::vector<double> scalars{at.time, static_cast<double>(at.step), at.kinetic};
  double strain = 0.0;
  MPI_Allreduce(&s->last_energy, &strain, 1, MPI_DOUBLE, MPI_SUM, d.comm);
  scalars.push_back(strain);
  long broken_local = 0, broken = 0;
  for (std::uint8_t b : d.bond_intact) broken_local += b ? 0 : 1;
  MPI_Allreduce(&broken_local, &broken, 1, MPI_LONG, MPI_SUM, d.comm);
  const long bonds = d.global_bonds();
  scalars.push_back(bonds > 0 ? static_cast<double>(broken) / static_cast<double>(bonds) : 0.0);
  if (contact) { // after the evaluation: its contact energy is of this state
    scalars.push_back(contact->contact_energy());
    scalars.push_back(contact->external_work());
  }
  { // Energy balance (src/run/stability.cpp), after the evaluation: contact energy is current.
    const EnergyLedger::Balance b = s->ledger_->balance(
        at.prescribed_kinetic_local, scalars[2], scalars[3], contact ? scalars[5] : 0.0, s->terms_);
    scalars.insert(scalars.end(), {b.external_work, b.dissipated, b.error});
  }
  if (!correspondence.empty()) { // points with a singular K, after this state's evaluation
    long unsupported = 0;
    for (const CorrespondenceTerm* c : correspondence) unsupported += c->unsupported_points();
    scalars.push_back(static_cast<double>(unsupported));
  }
  std::vector<double> vectors;
  const std::vector<double> force = s->body_forces();
  for (std::size_t r = 0; r < rigid_bodies.size(); ++r)
    for (int c = 0; c < 3; ++c) vectors.push_back(force[3 * rigid_bodies[r] + c]);
  for (std::size_t r = 0; r < rigid_bodies.size(); ++r)
    for (int c = 0; c < 3; ++c)
      vectors.push_back(rigid_centroid[3 * r + c] +
                        at.rigid_sums[4 * r + c] / std::max(1.0, at.rigid_sums[4 * r + 3]));
  history->append(scalars, vectors);
}

namespace {
bool is_state_field(const std::string& name) {
  return name == "displacement" || name == "velocity";
}
} // namespace

RunMonitor::SnapshotAtState RunMonitor::read_snapshot(long step, double time) {
  SnapshotAtState shot;
  shot.step = step;
  shot.time = time;
  for (const std::string& name : s->scene().output.fields)
    if (is_state_field(name)) {
      std::vector<double> values;
      s->local_field(name, values);
      shot.state_fields.push_back(s->domain().natural_block(values.data(), 3));
    }
  return shot;
}

void RunMonitor::write_snapshot(const SnapshotAtState& shot) {
  Domain& d = s->domain();
  std::vector<FieldBlock> blocks;
  std::vector<std::vector<double>> natural; // keeps the blocks' data alive until written
  natural.reserve(s->scene().output.fields.size());
  std::size_t next_state_field = 0;
  for (const std::string& name : s->scene().output.fields) {
    if (name == "body") continue; // written once with the positions
    if (is_state_field(name)) {
      blocks.push_back({name, 3, shot.state_fields[next_state_field++].data()});
      continue;
    }
    std::vector<double> values;
    s->local_field(name, values);
    natural.push_back(d.natural_block(values.data(), 1));
    blocks.push_back({name, 1, natural.back().data()});
  }
  fields->write_snapshot(shot.step, shot.time, blocks);
}

void RunMonitor::snapshot(long step, double time) {
  write_snapshot(read_snapshot(step, time));
}

void RunMonitor::progress(long step, double time, bool force) {
  if (quiet || s->domain().rank != 0) return;
  const double now = wall_seconds();
  if (!force && now - last_progress < s->scene().output.progress_seconds) return;
  last_progress = now;
  PetscInt max_steps = 0;
  TSGetMaxSteps(s->ts_, &max_steps);
  const long done = step - first_step, total = max_steps - first_step;
  const double per_step = done > 0 ? (now - start_wall) / static_cast<double>(done) : 0.0;
  const double eta = per_step * static_cast<double>(total - done);
  std::printf("icepd: step %ld/%ld (%.1f%%)  t = %.6g s  %.3g ms/step  elapsed %s  ETA %s\n", step,
              static_cast<long>(max_steps),
              total > 0 ? 100.0 * static_cast<double>(done) / static_cast<double>(total) : 100.0,
              time, 1e3 * per_step, seconds(now - start_wall).c_str(),
              done > 0 ? seconds(eta).c_str() : "-");
  std::fflush(stdout);
}

RunResult Solver::run(const RunOptions& options) {
  namespace fs = std::filesystem;
  RunMonitor mon;
  mon.s = this;
  mon.quiet = options.quiet;
  const std::string& dir = options.output_dir;
  const char* outputs[] = {"history.h5", "fields.h5", "fields.xdmf", "run.json"};
  if (!dir.empty()) {
    // A checkpoint is checked against this scene (and loaded) before anything in dir changes.
    const CheckpointInfo restart_info =
        options.restart.empty() ? CheckpointInfo{} : load_checkpoint(*this, options.restart);
    int problem = 0;
    std::string message;
    if (rank_ == 0) {
      std::error_code ec;
      const bool restarting = !options.restart.empty();
      for (const char* f : {"history.h5", "fields.h5"})
        if (restarting && !fs::exists(fs::path(dir) / f)) {
          problem = 1;
          message = "icepd: --restart continues the run in its output directory, but '" + dir +
                    "' has no " + f + " (give -o the directory the checkpoint came from)";
        }
      for (const char* f : outputs)
        if (!restarting && !problem && fs::exists(fs::path(dir) / f)) {
          if (!options.overwrite) {
            problem = 1;
            message = "icepd: output directory '" + dir + "' already holds a run (" + f +
                      "); choose another -o DIR or pass --overwrite to replace it";
            break;
          }
          fs::remove(fs::path(dir) / f, ec);
        }
      if (!problem) {
        fs::create_directories(dir, ec);
        if (ec || !fs::is_directory(dir)) {
          problem = 1;
          message = "icepd: cannot create output directory '" + dir + "': " + ec.message();
        }
      }
      if (!problem)
        write_text_file_atomic((fs::path(dir) / "scene.yaml").string(), scene_.yaml_text);
    }
    MPI_Bcast(&problem, 1, MPI_INT, 0, comm_);
    if (problem) throw InputError(rank_ == 0 ? message : "output directory problem (see rank 0)");

    for (std::size_t b = 0; b < scene_.bodies.size(); ++b)
      if (scene_.bodies[b].rigid) {
        mon.rigid_bodies.push_back(static_cast<long>(b));
        double c[3] = {0, 0, 0};
        const long first = cloud_.body_first[b], last = cloud_.body_first[b + 1];
        for (long p = first; p < last; ++p)
          for (int a = 0; a < 3; ++a) c[a] += cloud_.position[3 * p + a];
        for (double& ca : c) mon.rigid_centroid.push_back(ca / static_cast<double>(last - first));
      }
    HistoryWriter::Columns cols;
    cols.scalars = {"time", "step", "kinetic_energy", "strain_energy", "damaged_fraction"};
    for (const auto& t : terms_)
      if (const auto* c = dynamic_cast<const ContactTerm*>(t.get())) mon.contact = c;
    if (mon.contact) cols.scalars.insert(cols.scalars.end(), {"contact_energy", "rigid_body_work"});
    // external_work: all prescribed motions (rigid bodies and velocity BCs), docs/stability.md.
    cols.scalars.insert(cols.scalars.end(),
                        {"external_work", "dissipated_energy", "energy_balance_error"});
    for (const auto& t : terms_)
      if (const auto* c = dynamic_cast<const CorrespondenceTerm*>(t.get()))
        mon.correspondence.push_back(c);
    if (!mon.correspondence.empty()) cols.scalars.push_back("unsupported_points");
    for (long b : mon.rigid_bodies) cols.vectors.push_back("force/" + scene_.bodies[b].name);
    for (long b : mon.rigid_bodies)
      cols.vectors.push_back("pile_position/" + scene_.bodies[b].name);
    std::map<std::string, std::string> attrs{{"scene", scene_.yaml_text},
                                             {"version", ICEPD_VERSION},
                                             {"scene_path", scene_.source_path}};
    mon.history =
        std::make_unique<HistoryWriter>(comm_, (fs::path(dir) / "history.h5").string(), cols, attrs,
                                        options.restart.empty() ? "create" : "append");
    std::vector<std::string> body_names;
    for (const Body& b : scene_.bodies) body_names.push_back(b.name);
    const long nf = domain_->natural_first, nr = domain_->natural_rows;
    mon.fields = std::make_unique<FieldWriter>(
        comm_, (fs::path(dir) / "fields.h5").string(), (fs::path(dir) / "fields.xdmf").string(),
        domain_->n_global, nf, nr, cloud_.position.data() + 3 * nf, cloud_.body.data() + nf,
        body_names, options.restart.empty() ? "create" : "append");
    if (!options.restart.empty()) {
      restart_history(*this, restart_info, *mon.history);
      std::error_code ec;
      if (rank_ == 0) fs::remove(fs::path(dir) / "run.json", ec); // running again: not complete
    }
    mon.checkpoints =
        std::make_unique<CheckpointSchedule>(*this, dir, mon.history.get(), options.quiet);
  }

  mon.guard = std::make_unique<StabilityGuard>(*this, GuardSettings::from_options());
  petsc_check(TSMonitorSet(ts_, monitor_cb, &mon, nullptr), "TSMonitorSet");
  PetscInt step0 = 0;
  petsc_check(TSGetStepNumber(ts_, &step0), "TSGetStepNumber");
  mon.first_step = step0;
  const long evals0 = force_evaluations;
  mon.start_wall = mon.last_progress = wall_seconds();
  MPI_Barrier(comm_);
  const double t0 = MPI_Wtime();
  const double cpu0 = process_cpu_seconds();
  std::exception_ptr failure;
  try {
    advance(planned_steps_ - step0);
    finish_sample(); // a sample after the last step the TS took (e.g. stopped by a signal)
  } catch (...) {
    failure = std::current_exception();
    pending_sample_ = nullptr; // an evaluation failed: its sample is not completed
  }
  const double wall = MPI_Wtime() - t0;
  // CPU time of the stepping loop on the busiest rank: what a loaded, shared box still
  // measures faithfully (tests/benchmarks/run-plate, docs/performance.md).
  const double cpu_local = process_cpu_seconds() - cpu0;
  double cpu_max = cpu_local;
  MPI_Allreduce(&cpu_local, &cpu_max, 1, MPI_DOUBLE, MPI_MAX, comm_);
  TSMonitorCancel(ts_);

  RunResult result;
  PetscInt steps = 0;
  double time = 0.0;
  TSGetStepNumber(ts_, &steps);
  TSGetTime(ts_, &time);
  result.steps = steps;
  result.time = time;
  result.wall_time_s = wall;
  const double bond_evals = static_cast<double>(domain_->global_bonds()) * // collective

                            static_cast<double>(force_evaluations - evals0);
  result.bond_updates_per_s = wall > 0 ? bond_evals / wall : 0.0;
  const bool interrupted = mon.checkpoints && mon.checkpoints->stopped();
  if (failure && mon.guard && mon.guard->tripped()) { // keep the evidence, then report
    PetscPopErrorHandler();
    failure = std::make_exception_ptr(StabilityError(mon.guard->message()));
    std::vector<long> diagnostic;
    if (mon.fields) {
      mon.snapshot(steps, time);
      diagnostic.push_back(steps);
      if (mon.guard->has_last_good() && mon.guard->last_good_step() != steps) {
        mon.guard->restore_last_good();
        mon.snapshot(mon.guard->last_good_step(), mon.guard->last_good_time());
        diagnostic.push_back(mon.guard->last_good_step());
      }
      mon.fields.reset(); // closes fields.h5 so the snapshots can be marked
    }
    mon.guard->write_report(dir, diagnostic);
  }
  if (mon.fields && !failure && !interrupted) mon.observe(steps, time, false, true, true);
  if (mon.history) mon.history->flush();
  mon.progress(steps, time, true);
  if (failure) std::rethrow_exception(failure);
  if (interrupted) { // the checkpoint holds the state; no final snapshot and no run.json
    result.interrupted = true;
    result.stop_signal = mon.checkpoints->stop_signal();
    result.checkpoint = mon.checkpoints->last_checkpoint();
    return result;
  }

  const long total_bonds = domain_->global_bonds();
  if (!dir.empty() && rank_ == 0) {
    JsonObject limits;
    for (const auto& [name, l] : dt_limits_) limits.emplace_back(name, l);
    JsonObject run{
        {"version", ICEPD_VERSION},
        {"scene", scene_.name},
        {"scene_path", scene_.source_path},
        {"ranks", ranks_},
        {"steps", result.steps},
        {"time_s", result.time},
        {"dt", dt_},
        {"dt_limits", limits},
        {"dt_governing_term", dt_governing_},
        {"energy_balance_error", ledger_->max_balance_error},
        {"integrator", scene_.time.integrator == Integrator::SymplecticEuler ? "symplectic_euler"
                                                                             : "velocity_verlet"},
        {"points", domain_->n_global},
        {"bonds", total_bonds},
        {"force_evaluations", force_evaluations - evals0},
        {"wall_time_s", wall},
        {"cpu_time_s", cpu_max},
        {"bond_updates_per_s", result.bond_updates_per_s},
        {"partition_imbalance", partition_stats_.imbalance},
        {"partition_edge_cut", partition_stats_.edge_cut},
        {"setup_s", setup_json()},
    };
    write_text_file_atomic((fs::path(dir) / "run.json").string(), to_json(JsonValue(run)));
  }
  return result;
}

JsonObject Solver::setup_json() const {
  JsonObject phases;
  for (const auto& [phase, sec] : setup_seconds_) phases.emplace_back(phase, sec);
  return phases;
}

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
  out << "ranks        " << ranks_ << ", partition "
      << (partition_stats_.method == PartitionMethod::Points ? "METIS on the bond graph"
                                                             : "METIS on the cell graph")
      << ", imbalance " << partition_stats_.imbalance << ", cut " << partition_stats_.edge_cut
      << ", ghosts " << ghosts << " (max " << ghost_max << " per rank)\n";
  out << "plan         (terms evaluated every step)\n";
  for (const auto& t : terms_) out << "  - " << t->describe() << "\n";
  bool any_bc = false;
  for (int p : prescribed_of_) any_bc = any_bc || p >= 0;
  out << "  - prescribed motion: " << prescribed_.size() << " groups"
      << (any_bc ? "" : " (none on rank 0)") << "\n";
  out << "  left out   :";
  if (!scene_.contact.enabled) out << " contact pass;";
  bool failure = false;
  for (const Material& m : scene_.materials)
    failure = failure || m.failure.kind != FailureKind::None;
  if (!failure) out << " bond breaking;";
  out << "\n";
  out << "dt limits   ";
  for (const auto& [name, l] : dt_limits_) out << " " << name << " = " << l << " s;";
  out << "\n";
  out << "dt           " << dt_ << " s (" << (scene_.time.dt_auto ? "auto" : "explicit")
      << ", governing term " << dt_governing_ << ")\n";
  out << "steps        " << planned_steps_
      << " (t_end = " << dt_ * static_cast<double>(planned_steps_) << " s), integrator "
      << (scene_.time.integrator == Integrator::SymplecticEuler ? "symplectic Euler"
                                                                : "velocity Verlet")
      << "\n";
  // Memory: per point state (x, u, v, force, ghosted u) and per bond (neighbour, length, flag).
  const double per_point = 8.0 * (3 + 6 + 3 + 3) + 8 + 4 + 8;
  const double per_bond = domain_->bytes_per_bond(); // this rank's (classed lengths: 6)
  double term_mem = 0.0;
  for (const auto& t : terms_) term_mem += t->memory_bytes();
  const double mem = per_point * static_cast<double>(cloud_.size) +
                     per_bond * static_cast<double>(bonds) + term_mem;
  out << "set-up      ";
  for (const auto& [phase, sec] : setup_seconds_) out << " " << phase << " " << sec << " s;";
  out << "\n";
  out << "memory       ~" << std::setprecision(3) << mem / 1048576.0 << " MiB for the state ("
      << per_point << " B/point, " << per_bond << " B/bond) + replicated point cloud "
      << 8.0 * 5 * static_cast<double>(cloud_.size) / 1048576.0 << " MiB per rank\n";
}

StepTiming Solver::measure_steps(double target_seconds, long max_steps) {
  StepTiming timing;
  if (planned_steps_ <= 0) {
    timing.failure = "the scene plans 0 steps";
    return timing;
  }
  // The run's per-step monitor without outputs or progress lines: the guard's check is part
  // of what every step of a run costs.
  RunMonitor mon;
  mon.s = this;
  mon.quiet = true;
  mon.guard = std::make_unique<StabilityGuard>(*this, GuardSettings::from_options());
  petsc_check(TSMonitorSet(ts_, monitor_cb, &mon, nullptr), "TSMonitorSet");
  // The cost of a step does not depend on -ts_max_time; only check steps past it.
  petsc_check(TSSetMaxTime(ts_, 1e300), "TSSetMaxTime");
  const auto step_number = [this] {
    PetscInt step = 0;
    petsc_check(TSGetStepNumber(ts_, &step), "TSGetStepNumber");
    return static_cast<long>(step);
  };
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
    TSMonitorCancel(ts_);
    if (!mon.guard->tripped()) throw;
    PetscPopErrorHandler(); // pushed by monitor_cb on the way out of TSSolve
    timing = StepTiming{};
    timing.failure = "a step failed: " + mon.guard->message();
    return timing;
  }
  TSMonitorCancel(ts_);
  return timing;
}

void Solver::report_estimate(std::ostream& out, const StepTiming& timing) const {
  if (rank_ != 0) return;
  if (!timing.failure.empty()) {
    out << "estimate     not measured: " << timing.failure << "\n";
    return;
  }
  const double total = timing.seconds_per_step * static_cast<double>(planned_steps_);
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
  out << "estimate     ~" << seconds(total) << " wall on " << ranks_ << " rank(s) (measured "
      << per_step.str() << " over " << timing.steps << " steps; not included: " << excluded
      << ")\n";
}

} // namespace icepd
