// RunState: the distributed state of one run. It owns the time stepper's solution [u | v]
// (3 + 3 values per owned point, PETSc order), the displacement with ghosts that force
// evaluations read, and the per-point data that turn forces into accelerations (prescribed
// motion, density). The evaluation, the guard, the checkpoints and the monitor all read and
// write the state through this interface.
#pragma once

#include "icepd/domain/boundaries.hpp"
#include "icepd/domain/discretization.hpp"
#include "icepd/domain/domain.hpp"
#include "icepd/domain/ghost_field.hpp"
#include "icepd/models/forces.hpp"
#include "icepd/scene/scene.hpp"

#include <petscvec.h>

#include <memory>
#include <string>
#include <vector>

namespace icepd {

// The active force terms of a run (the Plan), in evaluation order.
using Terms = std::vector<std::unique_ptr<ForceTerm>>;

class RunState {
public:
  // Collective: creates the vectors and sets the initial state (u = 0; v = the body's initial
  // velocity, or the prescribed one at t = 0).
  RunState(const Scene& scene, const PointCloud& cloud, Domain& domain, PrescribedMotion motion);
  ~RunState();
  RunState(const RunState&) = delete;
  RunState& operator=(const RunState&) = delete;

  const Scene& scene() const { return scene_; }
  const PointCloud& cloud() const { return cloud_; }
  Domain& domain() const { return domain_; }
  long n_owned() const { return domain_.n_owned; }

  // The time stepper's solution and the index sets of its u and v halves.
  Vec solution() const { return X_; }
  IS u_indices() const { return is_u_; }
  IS v_indices() const { return is_v_; }

  // Read views of the owned u and v (3 per point), valid until restore().
  const double* displacement() const;
  const double* velocity() const;
  void restore() const;

  // Write access to the owned u and v for as long as it lives (the read views are restored
  // first, so no stale view outlives a write).
  class Writable {
  public:
    explicit Writable(RunState& state);
    ~Writable();
    Writable(const Writable&) = delete;
    Writable& operator=(const Writable&) = delete;
    double* u = nullptr;
    double* v = nullptr;

  private:
    RunState& state_;
    PetscScalar* array_ = nullptr;
  };

  // The displacement with ghosts: an evaluation copies its u here and exchanges.
  GhostField& ghosted_u() { return *u_ghost_; }

  // Per owned point: index into prescribed() or -1 (free); density (kg/m^3, rigid points 0).
  const std::vector<int>& prescribed_of() const { return motion_.of_point; }
  const std::vector<Prescribed>& prescribed() const { return motion_.groups; }
  const std::vector<double>& density() const { return density_; }

  // Collective: kinetic energy of the deformable points (J).
  double kinetic_energy() const;

  // A per-point field of the owned points in local order: displacement, velocity (3 values a
  // point), damage, body, or a term's point field (1 value); zero if no active term has it.
  void local_field(const std::string& name, const Terms& terms, std::vector<double>& values) const;

private:
  void set_initial_state();

  const Scene& scene_;
  const PointCloud& cloud_;
  Domain& domain_;
  PrescribedMotion motion_;
  std::vector<double> density_;
  Vec X_ = nullptr; // [u | v] per rank
  IS is_u_ = nullptr, is_v_ = nullptr;
  std::unique_ptr<GhostField> u_ghost_;
  mutable Vec u_view_ = nullptr, v_view_ = nullptr;
  mutable const double* u_array_ = nullptr;
  mutable const double* v_array_ = nullptr;
};

} // namespace icepd
