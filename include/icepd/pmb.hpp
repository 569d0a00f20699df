// Bond-based prototype microelastic brittle model (Silling & Askari 2005).
// Pair force density f = c s e V_j with micromodulus c = 18 k / (pi delta^4), stretch s.
#pragma once

#include "icepd/forces.hpp"

namespace icepd {

class PmbTerm : public ForceTerm {
public:
  PmbTerm(const Scene& scene, Domain& domain, std::size_t material);
  std::string name() const override { return "pmb:" + material_name_; }
  std::string describe() const override;
  void add_forces(ForceInput& in) override;
  double stable_dt() const override;
  double micromodulus() const { return c_; }

private:
  Domain& d_;
  std::string material_name_;
  std::vector<std::int32_t> rows_;
  double c_ = 0.0, density_ = 0.0, critical_stretch_ = 0.0;
  bool failure_ = false;
};

} // namespace icepd
