// One force evaluation: u (owned, then ghosts by exchange) and v -> every term's forces -> the
// energy ledger -> accelerations a = f / rho (prescribed points: their prescribed acceleration).
#pragma once

#include "icepd/run/energy_ledger.hpp"
#include "icepd/run/run_state.hpp"

#include <petscvec.h>

#include <vector>

namespace icepd {

class ForceEvaluation {
public:
  ForceEvaluation(RunState& state, const Terms& terms, EnergyLedger& ledger);

  // A step's evaluation (counted) at displacement q (owned). velocity: the one that goes with q
  // (velocity-dependent forces, e.g. contact dashpots); null = the solution's, which the split
  // symplectic schemes update in place. Collective.
  void evaluate(double time, Vec q, Vec accel, bool want_energy, Vec velocity = nullptr);
  // An evaluation at u with energies that is not a step's (not counted). Collective.
  void diagnostic(double time, Vec u);
  // Collective: a diagnostic evaluation at the state's u, then its strain energy (J).
  double strain_energy(double time);
  // Collective: the strain energy of the last evaluation, reduced over ranks (J).
  double last_strain_energy() const;
  // Force evaluations of steps so far (diagnostic ones excluded).
  long count() const { return count_; }

private:
  RunState& state_;
  const Terms& terms_;
  EnergyLedger& ledger_;
  std::vector<double> force_; // 3 per owned point, work array
  long count_ = 0;
  double last_energy_ = 0.0; // this rank's, from the last evaluation (0 without want_energy)
};

} // namespace icepd
