// The PETSc time stepper of a run: TSBASICSYMPLECTIC (symplectic Euler or velocity Verlet) on
// RunState's solution X = [u | v], split by IS into "position" (q' = v) and "momentum"
// (v' = a(u), DeferredSample::evaluate), plus a whole-system RHS so any -ts_type also works.
#pragma once

#include "icepd/run/deferred_sample.hpp"
#include "icepd/run/run_state.hpp"
#include "icepd/scene/scene.hpp"

#include <petscts.h>

namespace icepd {

class Stepper {
public:
  // Collective. -ts_* options apply (TSSetFromOptions): read dt() and max_steps() back.
  Stepper(const Scene& scene, RunState& state, DeferredSample& sample, double dt, long max_steps);
  ~Stepper();
  Stepper(const Stepper&) = delete;
  Stepper& operator=(const Stepper&) = delete;

  TS ts() const { return ts_; }
  double dt() const;
  long max_steps() const;
  long step() const;
  double time() const;
  // Take n more steps (fewer if the TS stops early); an exception thrown in a PETSc callback
  // is rethrown here. Collective.
  void advance(long n);

private:
  RunState& state_;
  TS ts_ = nullptr;
};

} // namespace icepd
