// Force terms: each active piece of physics in a scene (a material model over the points of
// one material, the contact pass, ...) is one ForceTerm. The solver calls each active term
// once per right-hand-side evaluation; dispatch is per pass, never per bond.
#pragma once

#include "icepd/domain/domain.hpp"
#include "icepd/scene/scene.hpp"

#include <memory>
#include <string>
#include <vector>

namespace icepd {

struct ForceInput {
  double time = 0.0;
  const double* u = nullptr; // displacement, 3 per local point (owned + ghost), ghosts current
  const double* v = nullptr; // velocity, 3 per owned point
  double* force = nullptr;   // force density (N/m^3), 3 per owned point; terms add to it
  bool want_energy = false;  // accumulate this term's stored energy into `energy`
  double energy = 0.0;       // J, owned points only (reduced by the caller)
};

// A scalar column a term adds to history.h5 (ForceTerm::history_columns).
struct HistoryColumn {
  enum class Kind {
    StoredEnergy, // energy the state holds (J): part of E in the energy balance
    Energy,       // another energy (J), e.g. work done through the term
    Count,        // anything else, e.g. a number of points
  };
  std::string name;
  Kind kind = Kind::Count;
};

class ForceTerm {
public:
  virtual ~ForceTerm() = default;
  virtual std::string name() const = 0;
  // One-line description of what the term does per step, for `icepd check` (the Plan).
  virtual std::string describe() const = 0;
  virtual void add_forces(ForceInput& in) = 0;
  // Stable time step limit of this term (s), collective. +inf when it imposes none.
  virtual double stable_dt() const = 0;
  // Called once per completed step (bond breaking bookkeeping, etc.).
  virtual void end_step(double /*time*/) {}
  // Called after a restart replaced u, v and Domain::bond_intact from a checkpoint (time is the
  // checkpoint's): recompute anything derived from them (e.g. shape tensors of intact bonds).
  virtual void on_restart(double /*time*/) {}
  // State a restart needs beyond u, v and bond_intact (e.g. accumulated work), as values that
  // are the same on every rank (collective: reduce per-rank parts). Stored in checkpoints.
  virtual std::vector<double> checkpoint_state() const { return {}; }
  // Restore it (before on_restart), possibly on another rank count (e.g. give totals to rank 0).
  virtual void restore_checkpoint_state(const std::vector<double>& /*values*/) {}
  // Energy (J) lost by this rank's owned points to bond breaking since the start: the stored
  // energy of each bond side at the evaluation that broke it. Not collective (the energy
  // balance of src/run/stability.cpp reduces it).
  virtual double dissipated_energy() const { return 0.0; }
  // Bytes of memory the term holds, for `icepd check`.
  virtual double memory_bytes() const { return 0.0; }
  // Add this rank's share of the force (N) the term exerts on each rigid body, from the
  // deformable points' side: 3 values per body in Scene::bodies order. Reduced by the caller.
  virtual void add_body_forces(std::vector<double>& /*force_on_body*/) const {}
  // Per-point output fields this term can provide (e.g. "von_mises_stress"), owned points.
  virtual bool provides_field(const std::string& /*name*/) const { return false; }
  virtual void point_field(const std::string& /*name*/, std::vector<double>& /*owned*/) const {}
  // History columns this term adds. Energy kinds stand before the energy-balance columns, counts
  // after them; columns of one name from several terms are one column (their values added).
  virtual std::vector<HistoryColumn> history_columns() const { return {}; }
  // Append their values, in history_columns() order, after an evaluation with want_energy.
  // Collective: the values are reduced over ranks.
  virtual void history_values(std::vector<double>& /*values*/) const {}
  // Why stable_dt() is +inf although the term has points (e.g. none of them is supported), for
  // the error of an automatic dt that no term limits; "" when there is nothing to say.
  // Collective.
  virtual std::string unlimited_dt_reason() const { return ""; }
};

// Points of the domain that belong to bodies made of material `m` (owned, local indices).
std::vector<std::int32_t> owned_points_of_material(const Scene& scene, const Domain& domain,
                                                   std::size_t m);

// Build the material-model term for material index m of the scene (PMB, LPS, correspondence).
std::unique_ptr<ForceTerm> make_material_term(const Scene& scene, Domain& domain, std::size_t m);

} // namespace icepd
