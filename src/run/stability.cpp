#include "icepd/run/stability.hpp"

#include "icepd/domain/ghost_field.hpp"
#include "icepd/io/json.hpp"
#include "icepd/io/text_file.hpp"
#include "icepd/run/history.hpp"

#include <petscsys.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iomanip>
#include <limits>
#include <optional>
#include <sstream>

namespace icepd {

namespace {

std::string num(double x, int precision = 4) {
  std::ostringstream o;
  o << std::setprecision(precision) << x;
  return o.str();
}

// Guard reduction buffer: sums, then the first non-finite point (smallest scene id) and the
// fastest point (largest |v| dt / dx, ties to the smallest scene id), so the answer does not
// depend on the partition.
enum Slot {
  kKinetic,
  kPrescribedKinetic,
  kWork,
  kDissipated,
  kNanFlag,
  kNanPoint,
  kNanWhat, // 0 displacement, 1 velocity
  kStepRatio,
  kStepPoint,
  kSlots
};

void guard_reduce(void* in_v, void* inout_v, int* len, MPI_Datatype*) {
  for (int k = 0; k + kSlots <= *len; k += kSlots) {
    const double* a = static_cast<double*>(in_v) + k;
    double* b = static_cast<double*>(inout_v) + k;
    for (int s : {kKinetic, kPrescribedKinetic, kWork, kDissipated}) b[s] += a[s];
    if (a[kNanFlag] > 0 && (b[kNanFlag] == 0 || a[kNanPoint] < b[kNanPoint])) {
      b[kNanFlag] = 1;
      b[kNanPoint] = a[kNanPoint];
      b[kNanWhat] = a[kNanWhat];
    }
    if (a[kStepRatio] > b[kStepRatio] ||
        (a[kStepRatio] == b[kStepRatio] && a[kStepPoint] < b[kStepPoint])) {
      b[kStepRatio] = a[kStepRatio];
      b[kStepPoint] = a[kStepPoint];
    }
  }
}

} // namespace

void enforce_dt_limit(const Scene& scene, double dt, const std::map<std::string, double>& limits,
                      const std::string& source, int rank) {
  double limit = std::numeric_limits<double>::infinity();
  std::string governing;
  for (const auto& [name, l] : limits)
    if (l < limit) {
      limit = l;
      governing = name;
    }
  if (!(dt > limit)) return;
  if (!scene.time.allow_unstable_dt) {
    std::ostringstream msg;
    msg << "expected dt <= the stable limit " << std::setprecision(4) << limit << " s set by '"
        << governing << "', found " << dt << " s (from " << source
        << "); lower dt, use 'auto', or set time.allow_unstable_dt: true to run it anyway";
    scene.fail("time.dt", msg.str());
  }
  if (rank == 0)
    std::fprintf(stderr,
                 "icepd: warning: dt %.4g s (from %s) exceeds the stable limit %.4g s (%s); "
                 "running anyway (time.allow_unstable_dt)\n",
                 dt, source.c_str(), limit, governing.c_str());
}

// ---------------------------------------------------------------------------------------
// Guard

GuardSettings GuardSettings::from_options() {
  GuardSettings g;
  PetscBool set = PETSC_FALSE;
  PetscInt iv = 0;
  PetscReal rv = 0;
  if (PetscOptionsGetInt(nullptr, nullptr, "-icepd_guard_every", &iv, &set) == 0 && set)
    g.every = std::max<long>(1, iv);
  if (PetscOptionsGetReal(nullptr, nullptr, "-icepd_guard_max_step", &rv, &set) == 0 && set)
    g.max_step_fraction = rv;
  if (PetscOptionsGetReal(nullptr, nullptr, "-icepd_guard_runaway", &rv, &set) == 0 && set)
    g.runaway_factor = rv;
  if (PetscOptionsGetInt(nullptr, nullptr, "-icepd_inject_nan", &iv, &set) == 0 && set)
    g.inject_nan_step = iv;
  if (PetscOptionsGetInt(nullptr, nullptr, "-icepd_inject_runaway", &iv, &set) == 0 && set)
    g.inject_runaway_step = iv;
  if (PetscOptionsGetInt(nullptr, nullptr, "-icepd_inject_point", &iv, &set) == 0 && set)
    g.inject_point = iv;
  return g;
}

StabilityGuard::StabilityGuard(RunState& state, const Terms& terms, EnergyLedger& ledger,
                               ForceEvaluation& evaluation, const TimeStep& time_step,
                               const GuardSettings& settings)
    : state_(state), terms_(terms), ledger_(ledger), evaluation_(evaluation), time_step_(time_step),
      settings_(settings) {
  if (settings_.inject_point < 0) settings_.inject_point = state_.domain().n_global / 2;
}

void StabilityGuard::check(long step, double time) {
  if (tripped_) return;
  const bool inject = step == settings_.inject_nan_step || step == settings_.inject_runaway_step;
  if (!inject && step % settings_.every != 0) return;
  Domain& d = state_.domain();
  EnergyLedger& ledger = ledger_;
  const long n = d.n_owned;
  const double dx = state_.scene().spacing, dt = time_step_.dt;
  std::optional<RunState::Writable> access(std::in_place, state_);
  double* u = access->u;
  double* v = access->v;

  // Test hooks: corrupt the state so each guard can be seen to fire (docs/stability.md).
  if (step == settings_.inject_nan_step)
    for (long i = 0; i < n; ++i)
      if (d.scene_id[i] == settings_.inject_point) v[3 * i] = std::nan("");
  if (step == settings_.inject_runaway_step && ledger.has_reference) {
    // A uniform velocity with 10x the runaway threshold in kinetic energy on the free points.
    double mass_local = 0.0, mass = 0.0;
    for (long i = 0; i < n; ++i)
      if (state_.prescribed_of()[i] < 0) mass_local += state_.density()[i] * d.volume[i];
    MPI_Allreduce(&mass_local, &mass, 1, MPI_DOUBLE, MPI_SUM, d.comm);
    const double target = 10.0 * settings_.runaway_factor * reference_energy_;
    const double speed = mass > 0 ? std::sqrt(2.0 * target / mass) : 0.0;
    for (long i = 0; i < n; ++i)
      if (state_.prescribed_of()[i] < 0) {
        v[3 * i] = speed;
        v[3 * i + 1] = v[3 * i + 2] = 0.0;
      }
  }

  double buf[kSlots] = {};
  buf[kStepRatio] = -1.0;
  buf[kStepPoint] = std::numeric_limits<double>::max();
  buf[kNanPoint] = std::numeric_limits<double>::max();
  for (long i = 0; i < n; ++i) {
    const double* ui = u + 3 * i;
    const double* vi = v + 3 * i;
    const double sid = static_cast<double>(d.scene_id[i]);
    const bool bad_u = !std::isfinite(ui[0]) || !std::isfinite(ui[1]) || !std::isfinite(ui[2]);
    const bool bad_v = !std::isfinite(vi[0]) || !std::isfinite(vi[1]) || !std::isfinite(vi[2]);
    if ((bad_u || bad_v) && (buf[kNanFlag] == 0 || sid < buf[kNanPoint])) {
      buf[kNanFlag] = 1;
      buf[kNanPoint] = sid;
      buf[kNanWhat] = bad_v ? 1 : 0;
    }
    const double speed2 = vi[0] * vi[0] + vi[1] * vi[1] + vi[2] * vi[2];
    const double ratio = std::sqrt(speed2) * dt / dx;
    if (ratio > buf[kStepRatio]) { // owned points are not in scene-id order: tie to the smaller
      buf[kStepRatio] = ratio;
      buf[kStepPoint] = sid;
    } else if (ratio == buf[kStepRatio] && sid < buf[kStepPoint]) {
      buf[kStepPoint] = sid;
    }
    if (state_.density()[i] > 0) buf[kKinetic] += 0.5 * state_.density()[i] * d.volume[i] * speed2;
  }
  buf[kPrescribedKinetic] = ledger.local_prescribed_kinetic(v);
  buf[kWork] = ledger.local_constraint_work();
  buf[kDissipated] = EnergyLedger::local_dissipated(terms_);
  access.reset(); // before the evaluation below reads the state

  if (op_ == MPI_OP_NULL) MPI_Op_create(guard_reduce, 1, &op_);
  double total[kSlots];
  MPI_Allreduce(buf, total, kSlots, MPI_DOUBLE, op_, d.comm);

  if (!ledger.has_reference && total[kNanFlag] == 0) {
    const double strain = evaluation_.strain_energy(time);
    const double stored = term_stored_energy(terms_); // e.g. contact, of this evaluation
    ledger.has_reference = true;
    ledger.initial_energy = total[kKinetic] + strain + stored;
    ledger.initial_prescribed_kinetic = total[kPrescribedKinetic];
  }
  const double work = total[kPrescribedKinetic] - ledger.initial_prescribed_kinetic + total[kWork];
  reference_energy_ =
      std::max({std::abs(ledger.initial_energy), std::abs(work), ledger.energy_floor});

  if (total[kNanFlag] != 0)
    trip(step, time, total[kNanWhat] != 0 ? "velocity" : "displacement",
         static_cast<long>(total[kNanPoint]), "is not finite (NaN or Inf)");
  if (total[kStepRatio] > settings_.max_step_fraction)
    trip(step, time, "step length", static_cast<long>(total[kStepPoint]),
         "moves |v| dt = " + num(total[kStepRatio]) +
             " dx in one step (|v| = " + num(total[kStepRatio] * dx / dt) +
             " m/s), more than the allowed " + num(settings_.max_step_fraction) + " dx");

  if (total[kKinetic] > settings_.runaway_factor * reference_energy_)
    trip(step, time, "kinetic energy", static_cast<long>(total[kStepPoint]),
         num(total[kKinetic]) + " J exceeds " + num(settings_.runaway_factor) +
             " x max(|E0|, |W_ext|) = " + num(settings_.runaway_factor * reference_energy_) +
             " J (E0 = " + num(ledger.initial_energy) + " J, W_ext = " + num(work) +
             " J); the named point is the fastest, |v| = " + num(total[kStepRatio] * dx / dt) +
             " m/s");
  // A good state: keep it for the diagnostic snapshot of a later failure.
  const double* uu = state_.displacement();
  good_u_.assign(uu, uu + 3 * n);
  const double* vv = state_.velocity();
  good_v_.assign(vv, vv + 3 * n);
  state_.restore();
  good_step_ = step;
  good_time_ = time;
}

StabilityGuard::~StabilityGuard() {
  if (op_ != MPI_OP_NULL) MPI_Op_free(&op_);
}

std::string StabilityGuard::attribute_forces(long scene_id) {
  // Recompute every term's force on the point from the last good state (the state whose forces
  // produced the failing step), so the message can say which term pushed it.
  Domain& d = state_.domain();
  const long n = d.n_owned;
  long local = -1;
  for (long i = 0; i < n; ++i)
    if (d.scene_id[i] == scene_id) local = i;
  const bool from_good = good_u_.size() == static_cast<std::size_t>(3 * n) && good_step_ >= 0;
  GhostField ug(d, 3);
  const double* src = from_good ? good_u_.data() : state_.displacement();
  std::copy(src, src + 3 * n, ug.data());
  state_.restore();
  ug.exchange();
  const double* ul = ug.data();
  const std::vector<std::uint8_t> intact = d.bond_intact; // diagnostics must not break bonds
  std::vector<double> scratch(static_cast<std::size_t>(3 * n));
  std::vector<double> mag(terms_.size(), 0.0), total(mag.size(), 0.0);
  for (std::size_t k = 0; k < terms_.size(); ++k) {
    std::fill(scratch.begin(), scratch.end(), 0.0);
    ForceInput in;
    in.time = from_good ? good_time_ : 0.0;
    in.u = ul;
    in.force = scratch.data();
    terms_[k]->add_forces(in);
    d.bond_intact = intact;
    if (local >= 0) {
      const double* f = &scratch[3 * local];
      mag[k] = std::sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2]) * d.volume[local];
    }
  }
  MPI_Allreduce(mag.data(), total.data(), static_cast<int>(mag.size()), MPI_DOUBLE, MPI_SUM,
                d.comm);
  std::ostringstream o;
  o << "force on it by term at " << (from_good ? "the last good state (step " : "this state (")
    << (from_good ? std::to_string(good_step_) : std::string("no earlier check")) << "):";
  std::size_t largest = 0;
  for (std::size_t k = 0; k < total.size(); ++k) {
    o << (k ? ", " : " ") << terms_[k]->name() << " " << num(total[k], 3) << " N";
    if (total[k] > total[largest] || !std::isfinite(total[k])) largest = k;
  }
  if (!total.empty()) o << " (largest: " << terms_[largest]->name() << ")";
  return o.str();
}

void StabilityGuard::trip(long step, double time, const std::string& quantity, long scene_id,
                          const std::string& detail) {
  tripped_ = true;
  trip_step_ = step;
  trip_time_ = time;
  trip_quantity_ = quantity;
  trip_point_ = scene_id;
  const PointCloud& cloud = state_.cloud();
  std::ostringstream o;
  o << "stability guard stopped the run at step " << step << " (t = " << num(time, 6)
    << " s): " << quantity << " at point " << scene_id;
  if (scene_id >= 0 && scene_id < cloud.size) {
    const double* x = cloud.x(scene_id);
    o << " (body '" << state_.scene().bodies[cloud.body[scene_id]].name << "', reference position ("
      << num(x[0]) << ", " << num(x[1]) << ", " << num(x[2]) << ") m)";
  }
  o << " " << detail << "; " << attribute_forces(scene_id);
  // The dt limit each term sets: an exceeded one is the most likely cause.
  o << "; dt = " << num(time_step_.dt) << " s";
  bool exceeded = false;
  for (const auto& [name, limit] : time_step_.limits)
    if (time_step_.dt > limit) {
      o << (exceeded ? ", " : " exceeds the stable limit of ") << "'" << name << "' (" << num(limit)
        << " s)";
      exceeded = true;
    }
  if (!exceeded)
    o << " is within every term's stable limit (governing '" << time_step_.governing << "', "
      << num(time_step_.limits.count(time_step_.governing)
                 ? time_step_.limits.at(time_step_.governing)
                 : 0.0)
      << " s)";
  message_ = o.str();
  throw StabilityError(message_);
}

void StabilityGuard::restore_last_good() {
  if (!has_last_good()) return;
  RunState::Writable state(state_);
  std::copy(good_u_.begin(), good_u_.end(), state.u);
  std::copy(good_v_.begin(), good_v_.end(), state.v);
}

void StabilityGuard::write_report(const std::string& dir,
                                  const std::vector<long>& diagnostic_steps) const {
  namespace fs = std::filesystem;
  if (state_.domain().rank == 0 && !dir.empty()) {
    JsonArray steps;
    for (long st : diagnostic_steps) steps.emplace_back(st);
    JsonObject report{
        {"stopped_by", "stability guard"}, {"step", trip_step_},   {"time_s", trip_time_},
        {"quantity", trip_quantity_},      {"point", trip_point_}, {"last_good_step", good_step_},
        {"diagnostic_snapshots", steps},   {"message", message_}};
    write_text_file_atomic((fs::path(dir) / "guard.json").string(), to_json(JsonValue(report)));
  }
  MPI_Barrier(state_.domain().comm);
}

} // namespace icepd
