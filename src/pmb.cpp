#include "icepd/pmb.hpp"

#include <cmath>
#include <limits>
#include <numbers>

namespace icepd {

std::vector<std::int32_t> owned_points_of_material(const Scene& scene, const Domain& domain,
                                                   std::size_t m) {
  std::vector<std::int32_t> rows;
  for (long i = 0; i < domain.n_owned; ++i) {
    const Body& b = scene.bodies[domain.body[i]];
    if (!b.rigid && b.material == scene.materials[m].name)
      rows.push_back(static_cast<std::int32_t>(i));
  }
  return rows;
}

PmbTerm::PmbTerm(const Scene& scene, Domain& domain, std::size_t material)
    : d_(domain), material_name_(scene.materials[material].name),
      rows_(owned_points_of_material(scene, domain, material)) {
  const Material& mat = scene.materials[material];
  const double delta = scene.horizon();
  c_ = 18.0 * mat.bulk_modulus() / (std::numbers::pi * delta * delta * delta * delta);
  density_ = mat.density;
  failure_ = mat.failure.kind == FailureKind::CriticalStretch;
  critical_stretch_ = mat.failure.critical_stretch;
}

std::string PmbTerm::describe() const {
  return "bond-based PMB on material '" + material_name_ + "' (c = " + std::to_string(c_) +
         " N/m^6)" + (failure_ ? ", critical stretch " + std::to_string(critical_stretch_) : "") +
         "; 1 ghost exchange (u)";
}

namespace {

// One pass over the owned points of the material. Failure and energy are compile-time so the
// inner loop carries no unused branch.
template <bool Failure, bool Energy>
double pmb_pass(const std::int32_t* rows, std::size_t nrows, const long* offset,
                const std::int32_t* neighbor, const double* length, std::uint8_t* intact,
                const double* x, const double* u, const double* volume, double c, double sc,
                double* force) {
  double energy = 0.0;
  for (std::size_t r = 0; r < nrows; ++r) {
    const std::int32_t i = rows[r];
    const double yi0 = x[3 * i] + u[3 * i], yi1 = x[3 * i + 1] + u[3 * i + 1],
                 yi2 = x[3 * i + 2] + u[3 * i + 2];
    double f0 = 0.0, f1 = 0.0, f2 = 0.0, w = 0.0;
    for (long b = offset[i]; b < offset[i + 1]; ++b) {
      if (!intact[b]) continue;
      const std::int32_t j = neighbor[b];
      const double e0 = x[3 * j] + u[3 * j] - yi0, e1 = x[3 * j + 1] + u[3 * j + 1] - yi1,
                   e2 = x[3 * j + 2] + u[3 * j + 2] - yi2;
      const double dist = std::sqrt(e0 * e0 + e1 * e1 + e2 * e2);
      const double s = (dist - length[b]) / length[b];
      if constexpr (Failure) {
        if (s > sc) {
          intact[b] = 0;
          continue;
        }
      }
      const double t = c * s * volume[j] / dist;
      f0 += t * e0;
      f1 += t * e1;
      f2 += t * e2;
      if constexpr (Energy) w += 0.25 * c * s * s * length[b] * volume[j];
    }
    force[3 * i] += f0;
    force[3 * i + 1] += f1;
    force[3 * i + 2] += f2;
    if constexpr (Energy) energy += w * volume[i];
  }
  return energy;
}

} // namespace

void PmbTerm::add_forces(ForceInput& in) {
  const auto run = [&]<bool F, bool E>() {
    return pmb_pass<F, E>(rows_.data(), rows_.size(), d_.bond_offset.data(),
                          d_.bond_neighbor.data(), d_.bond_length.data(), d_.bond_intact.data(),
                          d_.x.data(), in.u, d_.volume.data(), c_, critical_stretch_, in.force);
  };
  double e = 0.0;
  if (failure_)
    e = in.want_energy ? run.template operator()<true, true>()
                       : run.template operator()<true, false>();
  else
    e = in.want_energy ? run.template operator()<false, true>()
                       : run.template operator()<false, false>();
  in.energy += e;
}

double PmbTerm::stable_dt() const {
  // Silling & Askari (2005), paper Eq. 16: dt < sqrt(2 rho / sum_j V_j c / |xi|).
  double local = std::numeric_limits<double>::infinity();
  for (std::int32_t i : rows_) {
    double sum = 0.0;
    for (long b = d_.bond_offset[i]; b < d_.bond_offset[i + 1]; ++b)
      sum += d_.volume[d_.bond_neighbor[b]] * c_ / d_.bond_length[b];
    if (sum > 0.0) local = std::min(local, std::sqrt(2.0 * density_ / sum));
  }
  double global = local;
  MPI_Allreduce(&local, &global, 1, MPI_DOUBLE, MPI_MIN, d_.comm);
  return global;
}

} // namespace icepd
