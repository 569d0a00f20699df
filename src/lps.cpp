#include "icepd/lps.hpp"

#include "icepd/rank_values.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace icepd {

namespace {

void check(PetscErrorCode code, const char* what) {
  if (code != 0) throw std::runtime_error(std::string("PETSc error in ") + what);
}

double influence(InfluenceKind kind, double length, double horizon) {
  switch (kind) {
  case InfluenceKind::Constant:
    return 1.0;
  case InfluenceKind::Inverse:
    return horizon / length;
  case InfluenceKind::Gaussian:
    return std::exp(-(length * length) / (horizon * horizon));
  }
  return 1.0;
}

// Owned values of `values` (n_local entries) to the ghost entries through a ghosted Vec.
void exchange_to_ghosts(Vec ghosted, std::vector<double>& values, long n_owned) {
  Vec local = nullptr;
  double* a = nullptr;
  check(VecGhostGetLocalForm(ghosted, &local), "VecGhostGetLocalForm");
  check(VecGetArray(local, &a), "VecGetArray");
  std::copy(values.begin(), values.begin() + n_owned, a);
  check(VecRestoreArray(local, &a), "VecRestoreArray");
  check(VecGhostRestoreLocalForm(ghosted, &local), "VecGhostRestoreLocalForm");
  check(VecGhostUpdateBegin(ghosted, INSERT_VALUES, SCATTER_FORWARD), "VecGhostUpdateBegin");
  check(VecGhostUpdateEnd(ghosted, INSERT_VALUES, SCATTER_FORWARD), "VecGhostUpdateEnd");
  const double* r = nullptr;
  check(VecGhostGetLocalForm(ghosted, &local), "VecGhostGetLocalForm");
  check(VecGetArrayRead(local, &r), "VecGetArrayRead");
  std::copy(r + n_owned, r + values.size(), values.begin() + n_owned);
  check(VecRestoreArrayRead(local, &r), "VecRestoreArrayRead");
  check(VecGhostRestoreLocalForm(ghosted, &local), "VecGhostRestoreLocalForm");
}

// What a bond break costs: the energy the broken bond side held (docs/models.md, LPS).
struct BreakBook {
  const double* volume = nullptr;     // per local point
  const double* shear_coef = nullptr; // per local point: 15 mu / m
  double k = 0.0;
  std::vector<long>* broken = nullptr;      // scratch: bonds of the row broken now
  std::vector<double>* extension = nullptr; // scratch: their extension e
  double dissipated = 0.0;                  // J, added to
};

// Pass 1: dilatation of each owned point of the material over its intact bonds, in stored
// order. Bonds stretched beyond s_c break here, before they carry force; the stretch is
// computed from the same two positions at both ends, so both copies of a bond break together.
// A break books the bond's share of W_i V_i in the state just before it (every bond intact at
// the start of the pass): V_i w V_n [3k/(2m) theta |xi| e + (15mu/(2m)) (e - theta |xi|/3)^2],
// the terms whose sum over the family is W_i V_i.
template <bool Failure>
void dilatation_pass(const std::int32_t* rows, std::size_t nrows, const long* offset,
                     const std::int32_t* neighbor, const double* length, std::uint8_t* intact,
                     const double* weight_volume, const double* inv_m, const double* y, double sc,
                     double* theta, [[maybe_unused]] BreakBook& book) {
  for (std::size_t r = 0; r < nrows; ++r) {
    const std::int32_t i = rows[r];
    const double yi0 = y[3 * i], yi1 = y[3 * i + 1], yi2 = y[3 * i + 2];
    double sum = 0.0, broken_sum = 0.0;
    for (long b = offset[i]; b < offset[i + 1]; ++b) {
      if (!intact[b]) continue;
      const std::int32_t j = neighbor[b];
      const double d0 = y[3 * j] - yi0, d1 = y[3 * j + 1] - yi1, d2 = y[3 * j + 2] - yi2;
      const double dist = std::sqrt(d0 * d0 + d1 * d1 + d2 * d2);
      const double e = dist - length[b];
      if constexpr (Failure) {
        if (e > sc * length[b]) {
          intact[b] = 0;
          broken_sum += weight_volume[b] * length[b] * e;
          book.broken->push_back(b);
          book.extension->push_back(e);
          continue;
        }
      }
      sum += weight_volume[b] * length[b] * e;
    }
    theta[i] = 3.0 * inv_m[i] * sum;
    if constexpr (Failure) {
      if (book.broken->empty()) continue;
      // Same (stored) order as the intact sum: the pre-break dilatation of the whole family.
      const double theta_before = 3.0 * inv_m[i] * (sum + broken_sum);
      double w = 0.0;
      for (std::size_t q = 0; q < book.broken->size(); ++q) {
        const long b = (*book.broken)[q];
        const double e = (*book.extension)[q];
        const double ed = e - theta_before / 3.0 * length[b];
        w += weight_volume[b] * (1.5 * book.k * inv_m[i] * theta_before * length[b] * e +
                                 0.5 * book.shear_coef[i] * ed * ed);
      }
      book.dissipated += w * book.volume[i];
      book.broken->clear();
      book.extension->clear();
    }
  }
}

// Pass 2: f_i = sum_n w V_n [(D_i + D_n) |xi| + (S_i + S_n) e] M, D = (3k - 5mu) theta / m,
// S = 15 mu / m. Energy W_i = k theta^2 / 2 + (S_i / 2) sum w V_n (e - theta |xi| / 3)^2.
template <bool Energy>
double force_pass(const std::int32_t* rows, std::size_t nrows, const long* offset,
                  const std::int32_t* neighbor, const double* length, const std::uint8_t* intact,
                  const double* weight_volume, const double* dil_coef, const double* shear_coef,
                  const double* theta, const double* y, const double* volume, double k,
                  double* force) {
  double energy = 0.0;
  for (std::size_t r = 0; r < nrows; ++r) {
    const std::int32_t i = rows[r];
    const double yi0 = y[3 * i], yi1 = y[3 * i + 1], yi2 = y[3 * i + 2];
    const double di = dil_coef[i], si = shear_coef[i], third_theta = theta[i] / 3.0;
    double f0 = 0.0, f1 = 0.0, f2 = 0.0, w = 0.0;
    for (long b = offset[i]; b < offset[i + 1]; ++b) {
      if (!intact[b]) continue;
      const std::int32_t j = neighbor[b];
      const double d0 = y[3 * j] - yi0, d1 = y[3 * j + 1] - yi1, d2 = y[3 * j + 2] - yi2;
      const double dist = std::sqrt(d0 * d0 + d1 * d1 + d2 * d2);
      const double e = dist - length[b];
      const double t =
          weight_volume[b] * ((di + dil_coef[j]) * length[b] + (si + shear_coef[j]) * e) / dist;
      f0 += t * d0;
      f1 += t * d1;
      f2 += t * d2;
      if constexpr (Energy) {
        const double ed = e - third_theta * length[b];
        w += weight_volume[b] * ed * ed;
      }
    }
    force[3 * i] += f0;
    force[3 * i + 1] += f1;
    force[3 * i + 2] += f2;
    if constexpr (Energy) energy += (0.5 * k * theta[i] * theta[i] + 0.5 * si * w) * volume[i];
  }
  return energy;
}

} // namespace

LpsTerm::LpsTerm(const Scene& scene, Domain& domain, std::size_t material)
    : d_(domain), material_name_(scene.materials[material].name),
      rows_(owned_points_of_material(scene, domain, material)) {
  const Material& mat = scene.materials[material];
  const double horizon = scene.horizon();
  k_ = mat.bulk_modulus();
  mu_ = mat.shear_modulus();
  density_ = mat.density;
  influence_ = mat.influence;
  failure_ = mat.failure.kind == FailureKind::CriticalStretch;
  critical_stretch_ = mat.failure.critical_stretch;

  const long n_local = d_.n_local();
  const auto nl = static_cast<std::size_t>(n_local);
  weight_volume_.assign(static_cast<std::size_t>(d_.n_bonds()), 0.0);
  inv_m_.assign(nl, 0.0);
  shear_coef_.assign(nl, 0.0);
  dil_coef_.assign(nl, 0.0);
  theta_.assign(nl, 0.0);
  y_.assign(3 * nl, 0.0);

  // Weighted volume in the reference configuration over the whole initial family. It is not
  // updated when bonds break (as in LAMMPS peri/lps); theta then sums the intact bonds only.
  for (std::int32_t i : rows_) {
    double m = 0.0;
    for (long b = d_.bond_offset[i]; b < d_.bond_offset[i + 1]; ++b) {
      const double len = d_.bond_length[b];
      weight_volume_[b] = influence(influence_, len, horizon) * d_.volume[d_.bond_neighbor[b]];
      m += weight_volume_[b] * len * len;
    }
    inv_m_[i] = m > 0.0 ? 1.0 / m : 0.0;
  }
  theta_ghosted_ = d_.make_ghosted(1);
  exchange_to_ghosts(theta_ghosted_, inv_m_, d_.n_owned);
  for (std::size_t p = 0; p < nl; ++p) shear_coef_[p] = 15.0 * mu_ * inv_m_[p];
}

LpsTerm::~LpsTerm() {
  VecDestroy(&theta_ghosted_);
}

std::string LpsTerm::describe() const {
  static const char* kInfluenceName[] = {"constant", "delta/|xi|", "gaussian"};
  std::ostringstream o;
  o << "state-based LPS on material '" << material_name_ << "' (k = " << k_ << " Pa, mu = " << mu_
    << " Pa, influence " << kInfluenceName[static_cast<int>(influence_)] << ")";
  if (failure_) o << ", critical stretch " << critical_stretch_;
  o << "; 2 passes (dilatation, force), 2 ghost exchanges (u, theta)";
  return o.str();
}

std::vector<double> LpsTerm::weighted_volume() const {
  std::vector<double> m(inv_m_.size(), 0.0);
  for (std::size_t p = 0; p < m.size(); ++p) m[p] = inv_m_[p] > 0.0 ? 1.0 / inv_m_[p] : 0.0;
  return m;
}

void LpsTerm::energy_density(std::vector<double>& owned) const {
  owned.assign(static_cast<std::size_t>(d_.n_owned), 0.0);
  for (std::int32_t i : rows_) {
    const double* yi = &y_[3 * i];
    double w = 0.0;
    for (long b = d_.bond_offset[i]; b < d_.bond_offset[i + 1]; ++b) {
      if (!d_.bond_intact[b]) continue;
      const double* yj = &y_[3 * d_.bond_neighbor[b]];
      const double d0 = yj[0] - yi[0], d1 = yj[1] - yi[1], d2 = yj[2] - yi[2];
      const double e = std::sqrt(d0 * d0 + d1 * d1 + d2 * d2) - d_.bond_length[b];
      const double ed = e - theta_[i] / 3.0 * d_.bond_length[b];
      w += weight_volume_[b] * ed * ed;
    }
    owned[i] = 0.5 * k_ * theta_[i] * theta_[i] + 0.5 * shear_coef_[i] * w;
  }
}

void LpsTerm::add_forces(ForceInput& in) {
  const long n_local = d_.n_local();
  for (long c = 0; c < 3 * n_local; ++c) y_[c] = d_.x[c] + in.u[c];

  const std::size_t nrows = rows_.size();
  BreakBook book{d_.volume.data(), shear_coef_.data(),  k_,
                 &broken_scratch_, &extension_scratch_, 0.0};
  if (failure_)
    dilatation_pass<true>(rows_.data(), nrows, d_.bond_offset.data(), d_.bond_neighbor.data(),
                          d_.bond_length.data(), d_.bond_intact.data(), weight_volume_.data(),
                          inv_m_.data(), y_.data(), critical_stretch_, theta_.data(), book);
  else
    dilatation_pass<false>(rows_.data(), nrows, d_.bond_offset.data(), d_.bond_neighbor.data(),
                           d_.bond_length.data(), d_.bond_intact.data(), weight_volume_.data(),
                           inv_m_.data(), y_.data(), critical_stretch_, theta_.data(), book);
  dissipated_ += book.dissipated;
  exchange_to_ghosts(theta_ghosted_, theta_, d_.n_owned);
  const double c = 3.0 * k_ - 5.0 * mu_;
  for (long p = 0; p < n_local; ++p) dil_coef_[p] = c * theta_[p] * inv_m_[p];

  const auto run = [&]<bool E>() {
    return force_pass<E>(rows_.data(), nrows, d_.bond_offset.data(), d_.bond_neighbor.data(),
                         d_.bond_length.data(), d_.bond_intact.data(), weight_volume_.data(),
                         dil_coef_.data(), shear_coef_.data(), theta_.data(), y_.data(),
                         d_.volume.data(), k_, in.force);
  };
  in.energy += in.want_energy ? run.template operator()<true>() : run.template operator()<false>();
}

double LpsTerm::stable_dt() const {
  // Silling & Askari (2005) form (paper Eq. 16), dt < sqrt(2 rho / sum_n V_n C_in), with the
  // bond stiffness C_in = w (beta_i + beta_n), beta = max(9k, 15mu) / m. Why: writing
  // W_i = (3k - 5mu)/6 theta^2 + (15mu / 2m) sum w e^2 V and bounding theta^2 <= (9/m) sum w e^2 V
  // (Cauchy-Schwarz) gives W_i <= (beta_i / 2) sum w e^2 V, a bond-based energy whose Gershgorin
  // bound caps the largest eigenvalue of the linearised LPS operator.
  const double beta_coef = std::max(9.0 * k_, 15.0 * mu_);
  double local = std::numeric_limits<double>::infinity();
  for (std::int32_t i : rows_) {
    double sum = 0.0;
    for (long b = d_.bond_offset[i]; b < d_.bond_offset[i + 1]; ++b)
      sum += weight_volume_[b] * beta_coef * (inv_m_[i] + inv_m_[d_.bond_neighbor[b]]);
    if (sum > 0.0) local = std::min(local, std::sqrt(2.0 * density_ / sum));
  }
  double global = local;
  MPI_Allreduce(&local, &global, 1, MPI_DOUBLE, MPI_MIN, d_.comm);
  return global;
}

std::vector<double> LpsTerm::checkpoint_state() const {
  return gather_rank_values(d_.comm, {dissipated_});
}

void LpsTerm::restore_checkpoint_state(const std::vector<double>& values) {
  const std::vector<double> mine = scatter_rank_values(d_.comm, values);
  if (mine.size() == 1) dissipated_ = mine[0];
}

double LpsTerm::memory_bytes() const {
  return 8.0 * static_cast<double>(weight_volume_.size() + inv_m_.size() + shear_coef_.size() +
                                   dil_coef_.size() + theta_.size() + y_.size());
}

} // namespace icepd
