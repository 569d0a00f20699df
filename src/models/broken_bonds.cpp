#include "icepd/models/broken_bonds.hpp"

#include "icepd/core/rank_values.hpp"
#include "icepd/models/pmb.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <mpi.h>
#include <numbers>
#include <sstream>

namespace icepd {

BrokenBondCompressionTerm::BrokenBondCompressionTerm(const Scene& scene, Domain& domain,
                                                     std::size_t material)
    : d_(domain), material_name_(scene.materials[material].name),
      rows_(owned_points_of_material(scene, domain, material)) {
  const Material& mat = scene.materials[material];
  const double delta = scene.horizon();
  c_ = 18.0 * mat.bulk_modulus() / (std::numbers::pi * delta * delta * delta * delta);
  density_ = mat.density;
  restitution_ = mat.failure.restitution;
  zeta_ = damping_ratio_of_restitution(restitution_);
  if (zeta_ > 0.0) {
    damping_ = 2.0 * zeta_ * std::sqrt(c_ * density_);
    velocity_ = std::make_unique<GhostField>(d_, 3);
  }
  seen_broken_.assign(d_.bond_intact.size(), 0);
  on_restart(0.0);
}

std::string BrokenBondCompressionTerm::describe() const {
  std::ostringstream o;
  o << "broken bonds of material '" << material_name_
    << "' resist compression as PMB bonds (c = 18 k / (pi delta^4) = " << c_
    << " N/m^6), nothing in tension";
  if (zeta_ > 0.0)
    o << "; a dashpot per compressed pair for restitution " << restitution_ << " (zeta = " << zeta_
      << "), ghost exchange of v per evaluation";
  return o.str();
}

double BrokenBondCompressionTerm::damping_ratio_of_restitution(double e) {
  if (!(e < 1.0)) return 0.0;
  const double l = std::log(e);
  return -l / std::sqrt(std::numbers::pi * std::numbers::pi + l * l);
}

void BrokenBondCompressionTerm::on_restart(double /*time*/) {
  for (std::size_t b = 0; b < seen_broken_.size(); ++b) seen_broken_[b] = d_.bond_intact[b] ? 0 : 1;
}

void BrokenBondCompressionTerm::add_forces(ForceInput& in) {
  const double* u = in.u;
  const double* x = d_.x.data();
  const double* volume = d_.volume.data();
  // Dashpots need velocities; diagnostic evaluations without them get the springs only (every
  // rank alike, so the exchange stays collective).
  const bool damp = velocity_ != nullptr && in.v != nullptr;
  const double* v = nullptr;
  if (damp) {
    std::copy(in.v, in.v + 3 * d_.n_owned, velocity_->data());
    velocity_->exchange();
    v = velocity_->data();
  }
  double energy = 0.0, dissipation_power = 0.0;
  for (std::int32_t i : rows_) {
    double f[3] = {0.0, 0.0, 0.0}, w = 0.0, fd[3] = {0.0, 0.0, 0.0};
    for (long b = d_.bond_offset[i]; b < d_.bond_offset[i + 1]; ++b) {
      if (d_.bond_intact[b]) continue;
      const std::int32_t j = d_.bond_neighbor[b];
      double y[3];
      for (int a = 0; a < 3; ++a)
        y[a] = x[3 * j + a] + u[3 * j + a] - (x[3 * i + a] + u[3 * i + a]);
      const double dist = std::sqrt(y[0] * y[0] + y[1] * y[1] + y[2] * y[2]);
      const double len = d_.bond_length(b);
      const double s = (dist - len) / len;
      const bool fresh = !seen_broken_[b];
      seen_broken_[b] = 1;
      if (!(s < 0.0) || !(dist > 0.0)) continue;
      const double side = 0.25 * c_ * s * s * len * volume[j]; // this end's half, over V_i
      if (fresh) dissipated_ -= side * volume[i];
      const double t = c_ * s * volume[j] / dist;
      for (int a = 0; a < 3; ++a) f[a] += t * y[a];
      w += side;
      if (damp) {
        // Opening speed along the bond (> 0 separating); the dashpot resists it.
        const double opening =
            ((v[3 * j] - v[3 * i]) * y[0] + (v[3 * j + 1] - v[3 * i + 1]) * y[1] +
             (v[3 * j + 2] - v[3 * i + 2]) * y[2]) /
            dist;
        const double eta_per_vi = dashpot_per_volume(volume[i], volume[j], len);
        const double td = eta_per_vi * opening / dist;
        for (int a = 0; a < 3; ++a) fd[a] += td * y[a];
      }
    }
    if (damp) {
      // Work rate of the dashpot forces on this point (its share; the pair's sum is -eta w^2).
      dissipation_power -=
          (fd[0] * v[3 * i] + fd[1] * v[3 * i + 1] + fd[2] * v[3 * i + 2]) * volume[i];
      for (int a = 0; a < 3; ++a) f[a] += fd[a];
    }
    for (int a = 0; a < 3; ++a) in.force[3 * i + a] += f[a];
    energy += w * volume[i];
  }
  if (in.want_energy) in.energy += energy;
  if (!damp) return;
  if (!have_last_) {
    have_last_ = true;
  } else if (in.time > last_time_) {
    const double work =
        0.5 * (dissipation_power + last_dissipation_power_) * (in.time - last_time_);
    dissipated_ += work;
    dashpot_work_ += work;
  } else if (in.time < last_time_) {
    return; // an earlier stage of a multi-stage step: keep the latest sample
  }
  last_time_ = in.time;
  last_dissipation_power_ = dissipation_power;
}

// Every bond as a compressed PMB bond (Silling & Askari 2005). With dashpots, symplectic Euler
// on a damped oscillator is stable for omega dt <= 2 (sqrt(1 + z^2) - z); z is each point's own
// ratio with all its bonds compressed at once, C / (2 sqrt(K m)) over the sums of its pairs'
// eta and k (pessimistic: the bonds' directions differ).
double BrokenBondCompressionTerm::stable_dt() const {
  const double undamped = pmb_stable_dt(d_, rows_, c_, density_);
  if (!(zeta_ > 0.0)) return undamped;
  const double* volume = d_.volume.data();
  double factor = 1.0;
  for (std::int32_t i : rows_) {
    double eta = 0.0, k = 0.0;
    for (long b = d_.bond_offset[i]; b < d_.bond_offset[i + 1]; ++b) {
      const std::int32_t j = d_.bond_neighbor[b];
      const double len = d_.bond_length(b);
      eta += dashpot_per_volume(volume[i], volume[j], len);
      k += c_ * volume[j] / len;
    }
    if (!(k > 0.0)) continue;
    const double z = eta / (2.0 * std::sqrt(k * density_));
    factor = std::min(factor, std::sqrt(1.0 + z * z) - z);
  }
  double global = factor;
  MPI_Allreduce(&factor, &global, 1, MPI_DOUBLE, MPI_MIN, d_.comm);
  return undamped * global;
}

std::vector<double> BrokenBondCompressionTerm::checkpoint_state() const {
  // Undamped: [each rank's dissipated] as before. Damped: [last_time, have_last, then each
  // rank's dissipated and last dashpot power] (include/icepd/core/rank_values.hpp).
  if (!velocity_) return gather_rank_values(d_.comm, {dissipated_});
  std::vector<double> out{last_time_, have_last_ ? 1.0 : 0.0};
  const std::vector<double> per_rank =
      gather_rank_values(d_.comm, {dissipated_, last_dissipation_power_, dashpot_work_});
  out.insert(out.end(), per_rank.begin(), per_rank.end());
  return out;
}

void BrokenBondCompressionTerm::restore_checkpoint_state(const std::vector<double>& values) {
  if (!velocity_) {
    const std::vector<double> mine = scatter_rank_values(d_.comm, values);
    if (mine.size() == 1) dissipated_ = mine[0];
    return;
  }
  if (values.size() < 2) return;
  // Same rank count: each rank's own sums (bitwise continuation); else the totals on rank 0.
  const std::vector<double> mine =
      scatter_rank_values(d_.comm, std::vector<double>(values.begin() + 2, values.end()));
  if (mine.size() != 3) return;
  last_time_ = values[0];
  have_last_ = values[1] != 0.0;
  dissipated_ = mine[0];
  last_dissipation_power_ = mine[1];
  dashpot_work_ = mine[2];
}

std::vector<HistoryColumn> BrokenBondCompressionTerm::history_columns() const {
  if (!velocity_) return {};
  return {{"broken_bond_dashpot_dissipation", HistoryColumn::Kind::Energy}};
}

void BrokenBondCompressionTerm::history_values(std::vector<double>& values) const {
  if (!velocity_) return;
  double total = 0.0;
  MPI_Allreduce(&dashpot_work_, &total, 1, MPI_DOUBLE, MPI_SUM, d_.comm);
  values.push_back(total);
}

double BrokenBondCompressionTerm::memory_bytes() const {
  return static_cast<double>(seen_broken_.size()) +
         (velocity_ ? 24.0 * static_cast<double>(d_.n_local()) : 0.0);
}

} // namespace icepd
