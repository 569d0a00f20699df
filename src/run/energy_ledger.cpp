#include "icepd/run/energy_ledger.hpp"

#include "icepd/core/rank_values.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace icepd {

double EnergyLedger::local_dissipated(const std::vector<std::unique_ptr<ForceTerm>>& terms) {
  double d = 0.0;
  for (const auto& t : terms) d += t->dissipated_energy();
  return d;
}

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

} // namespace icepd
