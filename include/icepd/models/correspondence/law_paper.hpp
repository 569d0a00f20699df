// The paper's stress (Eq. 5, `stress: paper`): sigma = C:E taken as the Cauchy stress and
// P = J sigma F^-T, evaluated as sigma cof(F) (no division; finite as J -> 0).
#pragma once

#include "icepd/models/correspondence/law.hpp"

namespace icepd::corr::paper {

inline void first_piola(const double* h, const double* e, const Elastic& c, double* p) {
  double s[9];
  hooke(e, c, s);
  const double f[9] = {1.0 + h[0], h[1], h[2], h[3], 1.0 + h[4], h[5], h[6], h[7], 1.0 + h[8]};
  const double cof[9] = {
      f[4] * f[8] - f[5] * f[7], f[5] * f[6] - f[3] * f[8], f[3] * f[7] - f[4] * f[6],
      f[2] * f[7] - f[1] * f[8], f[0] * f[8] - f[2] * f[6], f[1] * f[6] - f[0] * f[7],
      f[1] * f[5] - f[2] * f[4], f[2] * f[3] - f[0] * f[5], f[0] * f[4] - f[1] * f[3]};
  mat_mul(s, cof, p);
}

inline void cauchy(const double* /*h*/, const double* e, const Elastic& c, double keep,
                   double* sigma) {
  hooke(e, c, sigma);
  for (int k = 0; k < 9; ++k) sigma[k] *= keep;
}

inline constexpr StressLaw law{"paper", "P = J (C:E) F^-T (Eq. 5)", &first_piola, &cauchy,
                               &hooke_energy_density};

} // namespace icepd::corr::paper
