// History samples and field snapshots without an extra force evaluation. Output taken after
// step n saves its state's u and lets the first evaluation of step n + 1, which with symplectic
// Euler (or RK) is at exactly that u, supply the energies, broken bonds, contact, body forces
// and stress. If the next evaluation is at another u (velocity Verlet drifts first), or none
// comes (end of the run), finish() evaluates the saved u itself first, as every sample did
// before. Either way the trajectory does not depend on how often the run samples.
#pragma once

#include "icepd/run/evaluation.hpp"
#include "icepd/run/run_state.hpp"

#include <petscvec.h>

#include <functional>

namespace icepd {

class DeferredSample {
public:
  DeferredSample(RunState& state, ForceEvaluation& evaluation);
  ~DeferredSample();
  DeferredSample(const DeferredSample&) = delete;
  DeferredSample& operator=(const DeferredSample&) = delete;

  // The momentum RHS (ForceEvaluation::evaluate); if a sample is waiting, this evaluation also
  // computes the energies and then completes it. Collective.
  void evaluate(double time, Vec q, Vec accel, bool want_energy, Vec velocity = nullptr);
  // Save the state's u and wait for an evaluation at it to run `complete` (at most one waits:
  // an earlier one is finished first). Collective.
  void defer(double time, std::function<void()> complete);
  // Collective; no-op if none is waiting.
  void finish();
  // Forget a waiting sample (an evaluation failed: it is not completed).
  void drop() { pending_ = nullptr; }

private:
  bool at_sampled_state(Vec q) const; // collective
  RunState& state_;
  ForceEvaluation& evaluation_;
  std::function<void()> pending_;
  Vec sampled_u_ = nullptr;
  double sampled_time_ = 0.0;
};

} // namespace icepd
