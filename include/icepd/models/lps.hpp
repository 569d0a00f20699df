// Ordinary state-based linear peridynamic solid (LPS; Silling, Epton, Weckner, Xu & Askari 2007).
// Per point: weighted volume m = sum w |xi|^2 V (reference configuration, once), dilatation
// theta = (3/m) sum w |xi| e V over intact bonds (e = |Y| - |xi|), scalar force state
// t = (3 k theta / m) w |xi| + (15 mu / m) w e^d with e^d = e - theta |xi| / 3, and force density
// f_i = sum_n (t_i<xi> + t_n<xi>) M V_n (M = unit deformed bond). Two passes per evaluation:
// dilatation of owned points, ghost exchange of theta, then forces. Critical-stretch failure.
#pragma once

#include "icepd/domain/ghost_field.hpp"
#include "icepd/models/forces.hpp"

#include <memory>

namespace icepd {

class LpsTerm : public ForceTerm {
public:
  // The AVX-512 passes run when built with them, KernelPath::Auto (core/simd.hpp) and the
  // lengths are classed with one volume; tests compare them with the scalar ones bitwise.
  LpsTerm(const Scene& scene, Domain& domain, std::size_t material);
  ~LpsTerm() override;
  LpsTerm(const LpsTerm&) = delete;
  LpsTerm& operator=(const LpsTerm&) = delete;

  std::string name() const override { return "lps:" + material_name_; }
  std::string describe() const override;
  void add_forces(ForceInput& in) override;
  double stable_dt() const override;
  double memory_bytes() const override;
  // Energy of the bond sides broken by this rank's points (dilatation pass, docs/models.md).
  double dissipated_energy() const override { return dissipated_; }
  std::vector<double> checkpoint_state() const override; // dissipated_, per rank
  void restore_checkpoint_state(const std::vector<double>& values) override;

  // Per local point (owned + ghost), from the last add_forces; 0 for points of other materials.
  const std::vector<double>& dilatation() const { return theta_; }
  // Weighted volume m (m^5 for constant influence), per local point.
  std::vector<double> weighted_volume() const;
  // Strain energy density W_i (J/m^3) per owned point (0 for other materials), from the state of
  // the last add_forces.
  void energy_density(std::vector<double>& owned) const;
  // True when add_forces runs the AVX-512 passes (classed lengths, uniform volume, AVX-512,
  // KernelPath::Auto).
  bool vector_kernel() const { return vector_kernel_; }
  double bulk_modulus() const { return k_; }
  double shear_modulus() const { return mu_; }

private:
  Domain& d_;
  std::string material_name_;
  InfluenceKind influence_ = InfluenceKind::Constant;
  std::vector<std::int32_t> rows_; // owned points of this material
  double k_ = 0.0, mu_ = 0.0, density_ = 0.0, critical_stretch_ = 0.0;
  bool failure_ = false;
  // w(|xi|) V_neighbor: per length class (weight_volume_class_, with its product with |xi| in
  // weight_length_class_) when the Domain's lengths are classed and every point has the same
  // volume (lattices), else per bond (weight_volume_).
  std::vector<double> weight_volume_;
  std::vector<double> weight_volume_class_, weight_length_class_;
  bool vector_kernel_ = false;     // the AVX-512 passes apply (classed, uniform volume)
  std::vector<double> inv_m_;      // per local point: 1 / m (0 for empty families)
  std::vector<double> shear_coef_; // per local point: 15 mu / m
  std::vector<double> dil_coef_;   // per local point: (3k - 5mu) theta / m, this evaluation
  std::vector<double> theta_;      // per local point
  std::vector<double> y_storage_;  // 4 per local point: x + u, and dil_coef in the 4th
  double* y_ = nullptr;            // y_storage_ from its first 64-byte boundary
  std::unique_ptr<GhostField> theta_field_; // theta exchange (owned -> ghosts)
  double dissipated_ = 0.0;                 // J, this rank's running sum (energy balance)
  // Bonds of one row broken in this pass, with their extension e, |xi| and w V_n (one per row
  // the vector pass interleaves).
  struct BreakScratch {
    std::vector<long> bond;
    std::vector<double> extension, length, weight;
  };
  std::vector<BreakScratch> break_scratch_;
};

} // namespace icepd
