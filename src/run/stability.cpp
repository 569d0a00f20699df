#include "icepd/run/stability.hpp"

#include "icepd/core/petsc_check.hpp"
#include "icepd/core/rank_values.hpp"
#include "icepd/domain/ghost_field.hpp"
#include "icepd/io/json.hpp"
#include "icepd/io/text_file.hpp"
#include "icepd/models/contact.hpp"
#include "icepd/run/solver.hpp"

#include <petscsys.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iomanip>
#include <limits>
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

double local_dissipated(const std::vector<std::unique_ptr<ForceTerm>>& terms) {
  double d = 0.0;
  for (const auto& t : terms) d += t->dissipated_energy();
  return d;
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
// EnergyLedger

EnergyLedger::EnergyLedger(const Scene& scene, const Domain& domain,
                           const std::vector<int>& prescribed_of,
                           const std::vector<double>& density)
    : d_(domain) {
  for (long i = 0; i < domain.n_owned; ++i)
    if (prescribed_of[i] >= 0 && !scene.bodies[domain.body[i]].rigid) {
      points_.push_back(static_cast<std::int32_t>(i));
      mass_.push_back(density[i] * domain.volume[i]);
    }
  double floor_local = 0.0;
  for (long i = 0; i < domain.n_owned; ++i) {
    const Body& b = scene.bodies[domain.body[i]];
    if (!b.rigid)
      floor_local += 0.5 * scene.material_of(b).bulk_modulus() * 9e-12 * domain.volume[i];
  }
  MPI_Allreduce(&floor_local, &energy_floor, 1, MPI_DOUBLE, MPI_SUM, domain.comm);
  energy_floor = std::max(energy_floor, std::numeric_limits<double>::min());
  last_u_.assign(3 * points_.size(), 0.0);
  last_f_.assign(3 * points_.size(), 0.0);
  rigid_ref_.assign(scene.bodies.size(), -1);
  for (long i = domain.n_local() - 1; i >= 0; --i)
    if (scene.bodies[domain.body[i]].rigid) rigid_ref_[domain.body[i]] = static_cast<int>(i);
  last_body_u_.assign(3 * scene.bodies.size(), 0.0);
  last_body_f_.assign(3 * scene.bodies.size(), 0.0);
  body_f_.assign(3 * scene.bodies.size(), 0.0);
}

void EnergyLedger::on_force_evaluation(const double* u, const double* force,
                                       const std::vector<std::unique_ptr<ForceTerm>>& terms) {
  double w = 0.0;
  for (std::size_t k = 0; k < points_.size(); ++k) {
    const std::int32_t i = points_[k];
    const double vol = d_.volume[i];
    for (int c = 0; c < 3; ++c) {
      const double ui = u[3 * i + c], fi = force[3 * i + c] * vol;
      if (have_last_) w -= 0.5 * (fi + last_f_[3 * k + c]) * (ui - last_u_[3 * k + c]);
      last_u_[3 * k + c] = ui;
      last_f_[3 * k + c] = fi;
    }
  }
  // Rigid bodies: this rank's share of the force on each body, times the body's displacement
  // increment (all its points move together).
  std::fill(body_f_.begin(), body_f_.end(), 0.0);
  for (const auto& t : terms) t->add_body_forces(body_f_);
  for (std::size_t b = 0; b < rigid_ref_.size(); ++b) {
    if (rigid_ref_[b] < 0) continue;
    const double* ub = u + 3 * rigid_ref_[b];
    for (int c = 0; c < 3; ++c) {
      const std::size_t k = 3 * b + c;
      // Work done on the body by the constraint = minus the work of the ice on the body.
      if (have_last_) w -= 0.5 * (body_f_[k] + last_body_f_[k]) * (ub[c] - last_body_u_[k]);
      last_body_u_[k] = ub[c];
      last_body_f_[k] = body_f_[k];
    }
  }
  have_last_ = true;
  work_local_ += w;
}

double EnergyLedger::local_prescribed_kinetic(const double* v) const {
  double e = 0.0;
  for (std::size_t k = 0; k < points_.size(); ++k) {
    const double* vi = v + 3 * points_[k];
    e += 0.5 * mass_[k] * (vi[0] * vi[0] + vi[1] * vi[1] + vi[2] * vi[2]);
  }
  return e;
}

double EnergyLedger::relative_error(double energy, double initial, double work, double dissipated,
                                    double floor) {
  const double scale = std::max({std::abs(initial), std::abs(work), floor});
  return std::abs(energy - initial - work + dissipated) / scale;
}

EnergyLedger::Balance EnergyLedger::balance(double prescribed_kinetic_local, double kinetic,
                                            double strain, double contact,
                                            const std::vector<std::unique_ptr<ForceTerm>>& terms) {
  double local[3] = {prescribed_kinetic_local, work_local_, local_dissipated(terms)};
  double total[3] = {0, 0, 0};
  MPI_Allreduce(local, total, 3, MPI_DOUBLE, MPI_SUM, d_.comm);
  const double energy = kinetic + strain + contact;
  if (!has_reference) {
    has_reference = true;
    initial_energy = energy;
    initial_prescribed_kinetic = total[0];
  }
  Balance b;
  b.external_work = total[0] - initial_prescribed_kinetic + total[1];
  b.dissipated = total[2];
  b.error = relative_error(energy, initial_energy, b.external_work, b.dissipated, energy_floor);
  if (std::isfinite(b.error))
    max_balance_error = std::max(max_balance_error, b.error);
  else
    max_balance_error = std::numeric_limits<double>::infinity();
  return b;
}

namespace {
constexpr std::size_t kLedgerScalars = 5; // E0, KE0, max error, has_reference, have_last
} // namespace

std::vector<double> EnergyLedger::state() const {
  // Per rank: [work, then per body: has a reference point, last u (3), last force share (3)].
  std::vector<double> mine{work_local_};
  for (std::size_t b = 0; b < rigid_ref_.size(); ++b) {
    mine.push_back(rigid_ref_[b] >= 0 ? 1.0 : 0.0);
    for (int c = 0; c < 3; ++c) mine.push_back(last_body_u_[3 * b + c]);
    for (int c = 0; c < 3; ++c) mine.push_back(last_body_f_[3 * b + c]);
  }
  // have_last_ is the same on every rank (the first evaluation is collective).
  std::vector<double> out{initial_energy, initial_prescribed_kinetic, max_balance_error,
                          has_reference ? 1.0 : 0.0, have_last_ ? 1.0 : 0.0};
  const std::vector<double> per_rank = gather_rank_values(d_.comm, mine);
  out.insert(out.end(), per_rank.begin(), per_rank.end());
  return out;
}

void EnergyLedger::restore(const std::vector<double>& values) {
  if (values.size() < kLedgerScalars + 2) return;
  initial_energy = values[0];
  initial_prescribed_kinetic = values[1];
  max_balance_error = values[2];
  has_reference = values[3] != 0.0;
  have_last_ = values[4] != 0.0;
  const std::vector<double> per_rank(values.begin() + kLedgerScalars, values.end());
  const std::size_t bodies = rigid_ref_.size(), block = 1 + 7 * bodies;
  if (static_cast<std::size_t>(per_rank[1]) != block) return;
  const auto written_ranks = static_cast<std::size_t>(per_rank[0]);
  const bool same_ranks = written_ranks == static_cast<std::size_t>(d_.ranks);
  const std::vector<double> mine = scatter_rank_values(d_.comm, per_rank);
  if (mine.size() != block) return;
  work_local_ = mine[0];
  if (same_ranks) {
    for (std::size_t b = 0; b < bodies; ++b)
      for (int c = 0; c < 3; ++c) {
        last_body_u_[3 * b + c] = mine[1 + 7 * b + 1 + c];
        last_body_f_[3 * b + c] = mine[1 + 7 * b + 4 + c];
      }
    return;
  }
  // Another rank count: every rank holding the body takes the displacement of a writing rank
  // that held it, and the lowest such rank the total force (the sum of the shares).
  for (std::size_t b = 0; b < bodies; ++b) {
    const int holds = rigid_ref_[b] >= 0 ? d_.rank : d_.ranks;
    int first_holder = d_.ranks;
    MPI_Allreduce(&holds, &first_holder, 1, MPI_INT, MPI_MIN, d_.comm);
    double u[3] = {0, 0, 0}, f[3] = {0, 0, 0};
    bool have_u = false;
    for (std::size_t r = 0; r < written_ranks; ++r) {
      const double* row = &per_rank[2 + r * block + 1 + 7 * b];
      if (row[0] != 0.0 && !have_u) {
        have_u = true;
        for (int c = 0; c < 3; ++c) u[c] = row[1 + c];
      }
      for (int c = 0; c < 3; ++c) f[c] += row[4 + c];
    }
    for (int c = 0; c < 3; ++c) {
      last_body_u_[3 * b + c] = u[c];
      last_body_f_[3 * b + c] = d_.rank == first_holder ? f[c] : 0.0;
    }
  }
}

std::vector<double> EnergyLedger::trapezoid_nodes() const {
  std::vector<double> owned6(static_cast<std::size_t>(6 * d_.n_owned), 0.0);
  for (std::size_t k = 0; k < points_.size(); ++k)
    for (int c = 0; c < 3; ++c) {
      owned6[static_cast<std::size_t>(6 * points_[k] + c)] = last_u_[3 * k + c];
      owned6[static_cast<std::size_t>(6 * points_[k] + 3 + c)] = last_f_[3 * k + c];
    }
  return owned6;
}

void EnergyLedger::restore_trapezoid_nodes(const std::vector<double>& owned6) {
  if (owned6.size() != static_cast<std::size_t>(6 * d_.n_owned)) return;
  for (std::size_t k = 0; k < points_.size(); ++k)
    for (int c = 0; c < 3; ++c) {
      last_u_[3 * k + c] = owned6[static_cast<std::size_t>(6 * points_[k] + c)];
      last_f_[3 * k + c] = owned6[static_cast<std::size_t>(6 * points_[k] + 3 + c)];
    }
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

StabilityGuard::StabilityGuard(Solver& solver, const GuardSettings& settings)
    : s_(solver), settings_(settings) {
  if (settings_.inject_point < 0) settings_.inject_point = s_.domain().n_global / 2;
}

void StabilityGuard::check(long step, double time) {
  if (tripped_) return;
  const bool inject = step == settings_.inject_nan_step || step == settings_.inject_runaway_step;
  if (!inject && step % settings_.every != 0) return;
  Domain& d = s_.domain();
  EnergyLedger& ledger = *s_.ledger_;
  const long n = d.n_owned;
  const double dx = s_.scene().spacing, dt = s_.dt();
  s_.restore_state();
  PetscScalar* a = nullptr;
  petsc_check(VecGetArray(s_.X_, &a), "VecGetArray");
  double* u = a;
  double* v = a + 3 * n;

  // Test hooks: corrupt the state so each guard can be seen to fire (docs/stability.md).
  if (step == settings_.inject_nan_step)
    for (long i = 0; i < n; ++i)
      if (d.scene_id[i] == settings_.inject_point) v[3 * i] = std::nan("");
  if (step == settings_.inject_runaway_step && ledger.has_reference) {
    // A uniform velocity with 10x the runaway threshold in kinetic energy on the free points.
    double mass_local = 0.0, mass = 0.0;
    for (long i = 0; i < n; ++i)
      if (s_.prescribed_of_[i] < 0) mass_local += s_.density_[i] * d.volume[i];
    MPI_Allreduce(&mass_local, &mass, 1, MPI_DOUBLE, MPI_SUM, d.comm);
    const double target = 10.0 * settings_.runaway_factor * reference_energy_;
    const double speed = mass > 0 ? std::sqrt(2.0 * target / mass) : 0.0;
    for (long i = 0; i < n; ++i)
      if (s_.prescribed_of_[i] < 0) {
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
    if (s_.density_[i] > 0) buf[kKinetic] += 0.5 * s_.density_[i] * d.volume[i] * speed2;
  }
  buf[kPrescribedKinetic] = ledger.local_prescribed_kinetic(v);
  buf[kWork] = ledger.local_constraint_work();
  buf[kDissipated] = local_dissipated(s_.terms_);
  petsc_check(VecRestoreArray(s_.X_, &a), "VecRestoreArray");

  if (op_ == MPI_OP_NULL) MPI_Op_create(guard_reduce, 1, &op_);
  double total[kSlots];
  MPI_Allreduce(buf, total, kSlots, MPI_DOUBLE, op_, d.comm);

  if (!ledger.has_reference && total[kNanFlag] == 0) {
    double contact = 0.0;
    const double strain = s_.strain_energy();
    for (const auto& t : s_.terms_)
      if (const auto* c = dynamic_cast<const ContactTerm*>(t.get())) contact = c->contact_energy();
    ledger.has_reference = true;
    ledger.initial_energy = total[kKinetic] + strain + contact;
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
  const double* uu = s_.displacement();
  good_u_.assign(uu, uu + 3 * n);
  const double* vv = s_.velocity();
  good_v_.assign(vv, vv + 3 * n);
  s_.restore_state();
  good_step_ = step;
  good_time_ = time;
}

StabilityGuard::~StabilityGuard() {
  if (op_ != MPI_OP_NULL) MPI_Op_free(&op_);
}

std::string StabilityGuard::attribute_forces(long scene_id) {
  // Recompute every term's force on the point from the last good state (the state whose forces
  // produced the failing step), so the message can say which term pushed it.
  Domain& d = s_.domain();
  const long n = d.n_owned;
  long local = -1;
  for (long i = 0; i < n; ++i)
    if (d.scene_id[i] == scene_id) local = i;
  const bool from_good = good_u_.size() == static_cast<std::size_t>(3 * n) && good_step_ >= 0;
  GhostField ug(d, 3);
  const double* src = from_good ? good_u_.data() : s_.displacement();
  std::copy(src, src + 3 * n, ug.data());
  s_.restore_state();
  ug.exchange();
  const double* ul = ug.data();
  const std::vector<std::uint8_t> intact = d.bond_intact; // diagnostics must not break bonds
  std::vector<double> scratch(static_cast<std::size_t>(3 * n));
  std::vector<double> mag(s_.terms_.size(), 0.0), total(mag.size(), 0.0);
  for (std::size_t k = 0; k < s_.terms_.size(); ++k) {
    std::fill(scratch.begin(), scratch.end(), 0.0);
    ForceInput in;
    in.time = from_good ? good_time_ : 0.0;
    in.u = ul;
    in.force = scratch.data();
    s_.terms_[k]->add_forces(in);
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
    o << (k ? ", " : " ") << s_.terms_[k]->name() << " " << num(total[k], 3) << " N";
    if (total[k] > total[largest] || !std::isfinite(total[k])) largest = k;
  }
  if (!total.empty()) o << " (largest: " << s_.terms_[largest]->name() << ")";
  return o.str();
}

void StabilityGuard::trip(long step, double time, const std::string& quantity, long scene_id,
                          const std::string& detail) {
  tripped_ = true;
  trip_step_ = step;
  trip_time_ = time;
  trip_quantity_ = quantity;
  trip_point_ = scene_id;
  const PointCloud& cloud = s_.cloud();
  std::ostringstream o;
  o << "stability guard stopped the run at step " << step << " (t = " << num(time, 6)
    << " s): " << quantity << " at point " << scene_id;
  if (scene_id >= 0 && scene_id < cloud.size) {
    const double* x = cloud.x(scene_id);
    o << " (body '" << s_.scene().bodies[cloud.body[scene_id]].name << "', reference position ("
      << num(x[0]) << ", " << num(x[1]) << ", " << num(x[2]) << ") m)";
  }
  o << " " << detail << "; " << attribute_forces(scene_id);
  // The dt limit each term sets: an exceeded one is the most likely cause.
  o << "; dt = " << num(s_.dt()) << " s";
  bool exceeded = false;
  for (const auto& [name, limit] : s_.dt_limits())
    if (s_.dt() > limit) {
      o << (exceeded ? ", " : " exceeds the stable limit of ") << "'" << name << "' (" << num(limit)
        << " s)";
      exceeded = true;
    }
  if (!exceeded)
    o << " is within every term's stable limit (governing '" << s_.dt_governing_term() << "', "
      << num(s_.dt_limits().count(s_.dt_governing_term())
                 ? s_.dt_limits().at(s_.dt_governing_term())
                 : 0.0)
      << " s)";
  message_ = o.str();
  throw StabilityError(message_);
}

void StabilityGuard::restore_last_good() {
  if (!has_last_good()) return;
  Domain& d = s_.domain();
  const long n = d.n_owned;
  s_.restore_state();
  PetscScalar* a = nullptr;
  petsc_check(VecGetArray(s_.X_, &a), "VecGetArray");
  std::copy(good_u_.begin(), good_u_.end(), a);
  std::copy(good_v_.begin(), good_v_.end(), a + 3 * n);
  petsc_check(VecRestoreArray(s_.X_, &a), "VecRestoreArray");
}

void StabilityGuard::write_report(const std::string& dir,
                                  const std::vector<long>& diagnostic_steps) const {
  namespace fs = std::filesystem;
  if (s_.domain().rank == 0 && !dir.empty()) {
    JsonArray steps;
    for (long st : diagnostic_steps) steps.emplace_back(st);
    JsonObject report{
        {"stopped_by", "stability guard"}, {"step", trip_step_},   {"time_s", trip_time_},
        {"quantity", trip_quantity_},      {"point", trip_point_}, {"last_good_step", good_step_},
        {"diagnostic_snapshots", steps},   {"message", message_}};
    write_text_file_atomic((fs::path(dir) / "guard.json").string(), to_json(JsonValue(report)));
  }
  MPI_Barrier(s_.domain().comm);
}

} // namespace icepd
