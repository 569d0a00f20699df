// Contact between deformable (ice) points and rigid bodies: the short-range repulsion of paper
// Eq. 17-20 (Madenci & Oterkus 2014; EMU). A deformable point j and a rigid point n closer than
// 2 r_sh push each other apart with the pair force density (N/m^6)
//   f_sh = c_sh (1 - |y_j - y_n| / (2 r_sh)) (y_j - y_n) / |y_j - y_n|   on j,
// c_sh = stiffness_factor * 18 k / (pi delta^4), r_sh = radius_factor * dx. The force density
// on j is sum_n f_sh V_n (N/m^3); the force on the rigid body is -sum_j sum_n f_sh V_n V_j (N),
// the exact negative of what the deformable points receive. Eq. 17 as printed, min{0, .}
// times the unit vector from n to j, would attract; docs/models.md "## Contact" explains.
//
// Rigid bodies with `representation: analytic` are treated as their exact moving cylinder or
// box surface instead of their lattice points: a frictionless normal penalty with the same
// law, as if one rigid point sat r_sh inside the surface under each deformable point.
//
// Optional (contact.damping_ratio = zeta > 0, not in the paper): a dashpot along each touching
// pair's normal n, force on j F_d = -eta (v_rel . n) n with v_rel = v_j - v_body (prescribed),
// eta = zeta 2 sqrt(k m_j), k = c_sh V_n V_j / (2 r_sh) the pair spring, m_j = rho V_j. The
// rigid body receives -F_d; the dashpots' dissipation is integrated in time and booked as
// dissipated_energy().
#pragma once

#include "icepd/models/forces.hpp"

#include <string>
#include <vector>

namespace icepd {

class ContactTerm : public ForceTerm {
public:
  // Every rigid point must be local (owned or ghost) on every rank (Solver ghosts them).
  ContactTerm(const Scene& scene, Domain& domain);
  std::string name() const override { return "contact"; }
  std::string describe() const override;
  void add_forces(ForceInput& in) override;
  double stable_dt() const override;
  double memory_bytes() const override;
  // Accumulated pile work and the last power sample (rank totals), for restarts.
  std::vector<double> checkpoint_state() const override;
  void restore_checkpoint_state(const std::vector<double>& values) override;
  // Force on each rigid body from this rank's deformable points at the last evaluation (N).
  void add_body_forces(std::vector<double>& force_on_body) const override;
  // Energy taken out by the contact dashpots on this rank since the start (J): integral of
  // sum eta (v_rel . n)^2 dt, trapezoid over the evaluation times. 0 without damping.
  double dissipated_energy() const override { return dissipated_; }

  // Contact energy sum over pairs of c_sh (2 r_sh - d)^2 / (4 r_sh) V_j V_n (J) at the last
  // evaluation with want_energy (the potential whose gradient is the pair force). Kept apart
  // from ForceInput::energy so the history can show it separately. Collective.
  double contact_energy() const;
  // Work done by the rigid bodies on the deformable points since the start (J):
  // integral of -F_body . v_body dt, trapezoid over the evaluation times. Collective.
  double external_work() const;
  // History columns contact_energy (stored) and rigid_body_work (= external_work()).
  std::vector<HistoryColumn> history_columns() const override;
  void history_values(std::vector<double>& values) const override;

  double shell_radius() const { return r_sh_; }
  // c_sh for deformable body b (N/m^6); 0 for rigid bodies.
  double shell_stiffness(std::size_t body) const { return c_sh_[body]; }
  // Upper bound on the number of lattice points (spacing 1) strictly within `radius` of an
  // arbitrary point: the most rigid points one deformable point can touch at once.
  static int max_lattice_points_within(double radius);

private:
  const Scene& scene_;
  Domain& d_;
  double r_sh_ = 0.0;
  std::vector<double> c_sh_; // per body
  // Per deformable body: eta / (V_j sqrt(V_n)) = 2 zeta sqrt(c_sh rho / (2 r_sh)); 0 = undamped.
  std::vector<double> damping_;
  bool damped_ = false;
  std::vector<std::int32_t> rows_;         // owned deformable points (local index)
  std::vector<std::int32_t> rigid_;        // local index of every point-represented rigid point,
                                           // in scene-id order
  std::vector<int> rigid_body_;            // body of rigid_[k]
  std::vector<int> analytic_bodies_;       // bodies with representation: analytic
  std::vector<std::int32_t> analytic_ref_; // one local rigid point per analytic body (its u)
  std::vector<double> rigid_y_;            // work: current positions of rigid_ (3 each)
  std::vector<long> candidates_;           // work
  std::vector<double> body_force_;         // 3 per body, this rank, last evaluation
  std::vector<double> body_velocity_;      // work: prescribed velocity, 3 per body
  double energy_ = 0.0;                    // this rank, last want_energy evaluation
  double work_ = 0.0, last_power_ = 0.0, last_time_ = 0.0;
  bool have_last_ = false;
  double dissipated_ = 0.0, last_dissipation_power_ = 0.0; // this rank, dashpots
};

// Stable-step limit from a prescribed rigid motion: the body must not move more than
// `fraction` of r_sh per step, dt <= fraction r_sh / |v| (else contact could be skipped over).
// Adds no force.
class RigidMotionLimit : public ForceTerm {
public:
  RigidMotionLimit(const Scene& scene, std::size_t body, double fraction = 0.1);
  std::string name() const override { return "rigid-motion:" + body_name_; }
  std::string describe() const override;
  void add_forces(ForceInput&) override {}
  double stable_dt() const override { return limit_; }

private:
  std::string body_name_;
  double speed_ = 0.0, fraction_ = 0.1, r_sh_ = 0.0, limit_ = 0.0;
};

} // namespace icepd
