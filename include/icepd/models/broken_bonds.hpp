// Broken bonds that still resist compression (`failure.broken_bonds: compression`,
// docs/models.md "Broken bonds in compression"). A broken bond whose ends are closer than its
// reference length pushes them apart as a PMB bond of the material's bulk modulus would:
// force density c s V_j along the deformed bond for s = |Y|/|xi| - 1 < 0, nothing in tension,
// with c = 18 k / (pi delta^4) and no other parameter. Crushed points then stay between the
// pile and the intact ice instead of passing through the lattice. Conservative (the spring
// energy 1/2 c s^2 |xi| V_i V_j per pair is stored energy); a bond that breaks while already
// compressed starts with energy it did not have, which is booked as negative dissipation so the
// balance stays closed. Per bond of the owned rows, in stored bond order: partition-invariant.
//
// With `failure.restitution: e` < 1, each compressed broken bond also carries a dashpot along
// the deformed bond, F_i = eta (v_rel . n) n on its owner i (v_rel = v_j - v_i, n = Y / |Y|),
// eta = 2 zeta sqrt(k m) with the pair spring k = c V_i V_j / |xi|, the pair's reduced mass
// m = rho V_i V_j / (V_i + V_j) and zeta = -ln e / sqrt(pi^2 + ln^2 e): a head-on collision of
// two points through one bond rebounds with e times its approach speed (the linear
// spring-dashpot's coefficient of restitution). e is a measured property of colliding ice, not
// a numerical knob (docs/models.md gives the published range). Ghost velocities come from one
// extra exchange of v per evaluation (only when e < 1); the dashpots' work is booked as
// dissipated energy, integrated over the evaluation times like the contact dashpots'.
#pragma once

#include "icepd/domain/ghost_field.hpp"
#include "icepd/models/forces.hpp"

#include <cmath>
#include <cstdint>
#include <memory>
#include <vector>

namespace icepd {

class BrokenBondCompressionTerm : public ForceTerm {
public:
  BrokenBondCompressionTerm(const Scene& scene, Domain& domain, std::size_t material);

  std::string name() const override { return "broken-bond-compression:" + material_name_; }
  std::string describe() const override;
  void add_forces(ForceInput& in) override;
  double stable_dt() const override;
  double dissipated_energy() const override { return dissipated_; }
  std::vector<double> checkpoint_state() const override;
  void restore_checkpoint_state(const std::vector<double>& values) override;
  void on_restart(double time) override;
  double memory_bytes() const override;
  // broken_bond_dashpot_dissipation (J, the dashpots' share of dissipated_energy), when damped.
  std::vector<HistoryColumn> history_columns() const override;
  void history_values(std::vector<double>& values) const override;
  // zeta of the pair dashpot for restitution e (0 < e <= 1; 0 for e = 1).
  static double damping_ratio_of_restitution(double e);

private:
  Domain& d_;
  std::string material_name_;
  std::vector<std::int32_t> rows_;
  double c_ = 0.0, density_ = 0.0;
  // Per bond: 1 once this term has seen it broken (a bond broken since is "new" this evaluation).
  std::vector<std::uint8_t> seen_broken_;
  double dissipated_ = 0.0; // J, this rank: minus the energy of bonds that broke compressed,
                            // plus the dashpots' work (integrated over evaluation times)
  // Dashpot (restitution < 1) of the pair (i, j) with reference length len, per V_i: eta / V_i.
  double dashpot_per_volume(double vi, double vj, double len) const {
    return damping_ * vj / std::sqrt(len * (vi + vj));
  }
  double restitution_ = 1.0, zeta_ = 0.0, damping_ = 0.0;
  std::unique_ptr<GhostField> velocity_; // owned + ghost v, only when damped
  bool have_last_ = false;
  double last_time_ = 0.0, last_dissipation_power_ = 0.0, dashpot_work_ = 0.0;
};

} // namespace icepd
