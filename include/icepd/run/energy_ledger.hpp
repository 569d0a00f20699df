// Energy bookkeeping of every run: the work done by the prescribed motions, the energy the
// terms dissipate and the relative energy-balance error. docs/stability.md derives the terms.
#pragma once

#include "icepd/domain/domain.hpp"
#include "icepd/models/forces.hpp"
#include "icepd/scene/scene.hpp"

#include <cstdint>
#include <memory>
#include <vector>

namespace icepd {

// Energy bookkeeping, local part (no communication): the work done by the prescribed motions
// and the energy dissipated by bond breaking. Fed by the solver after every force evaluation.
//
// A prescribed point p (velocity BC or rigid body point) is held on its path by a constraint
// force R_p = m_p a_p - f_p V_p (f = internal force density). Its work along the path is
//   W = sum_p [ Delta(1/2 m_p v_p^2) - integral f_p V_p . du_p ],
// the first part exact at each sample, the second by the trapezoid rule in displacement
// between consecutive force evaluations (exact for a linear response, independent of which
// time the integrator passes). A rigid body adds -integral F_body . du_body with F_body the
// force on it from the deformable points (ForceTerm::add_body_forces).
class EnergyLedger {
public:
  EnergyLedger(const Scene& scene, const Domain& domain, const std::vector<int>& prescribed_of,
               const std::vector<double>& density);
  // u: displacement of local points (owned + ghost); force: density of owned points, N/m^3.
  void on_force_evaluation(const double* u, const double* force,
                           const std::vector<std::unique_ptr<ForceTerm>>& terms);
  // This rank's integral -f V . du over prescribed deformable points + rigid body work (J).
  double local_constraint_work() const { return work_local_; }
  // This rank's kinetic energy of prescribed deformable points in v (owned, 3 per point).
  double local_prescribed_kinetic(const double* v) const;
  // This rank's energy dissipated by the terms (ForceTerm::dissipated_energy, summed).
  static double local_dissipated(const std::vector<std::unique_ptr<ForceTerm>>& terms);

  // Reference values, the same on every rank (set once by the first check or sample).
  bool has_reference = false;
  double initial_energy = 0.0;             // E0 = kinetic + strain (+ contact) at the start
  double initial_prescribed_kinetic = 0.0; // kinetic energy of prescribed points at the start
  double max_balance_error = 0.0;          // over samples

  // Collective: totals and the relative balance error of a state whose kinetic, strain and
  // contact energies (reduced) and this rank's local_prescribed_kinetic are given; updates
  // max_balance_error. Takes the kinetic part as a number so that a history sample can read
  // the velocities at its step and complete the balance after the next force evaluation.
  struct Balance {
    double external_work = 0.0, dissipated = 0.0, error = 0.0;
  };
  Balance balance(double prescribed_kinetic_local, double kinetic, double strain, double contact,
                  const std::vector<std::unique_ptr<ForceTerm>>& terms);
  // Relative error |E - E0 - W + D| / max(|E0|, |W|, floor).
  static double relative_error(double energy, double initial, double work, double dissipated,
                               double floor);
  // Energy below which the balance is round-off (J): the strain energy of the deformable
  // bodies at a uniform strain of 1e-6, 1/2 k (3e-6)^2 V summed (same on every rank).
  double energy_floor = 0.0;

  // For checkpoints (collective): the reference values and every rank's running sums (the
  // constraint work and each rigid body's last displacement and force share), the same on
  // every rank; restore() continues them on any rank count (include/icepd/core/rank_values.hpp).
  std::vector<double> state() const;
  void restore(const std::vector<double>& values);
  // The last trapezoid node (u, then f V) of each owned prescribed deformable point, 6 per
  // owned point (zero for the others): saved per point in scene-id order, so that the first
  // evaluation after a restart closes the same trapezoid as the uninterrupted run.
  std::vector<double> trapezoid_nodes() const;
  void restore_trapezoid_nodes(const std::vector<double>& owned6);

private:
  const Domain& d_;
  std::vector<std::int32_t> points_; // owned deformable prescribed points
  std::vector<double> mass_;         // their mass (kg)
  std::vector<double> last_u_, last_f_;
  std::vector<std::int32_t> rigid_ref_; // per body: a local point of the rigid body, or -1
  std::vector<double> last_body_u_, last_body_f_, body_f_;
  bool have_last_ = false;
  double work_local_ = 0.0;
};

} // namespace icepd
