// St. Venant-Kirchhoff (`stress: svk`): S = C:E the second Piola-Kirchhoff stress, P = F S;
// hyperelastic (P derives from W = 1/2 E:C:E) and objective.
#pragma once

#include "icepd/models/correspondence/law.hpp"

namespace icepd::corr::svk {

inline void first_piola(const double* h, const double* e, const Elastic& c, double* p) {
  double s[9];
  hooke(e, c, s);
  const double f[9] = {1.0 + h[0], h[1], h[2], h[3], 1.0 + h[4], h[5], h[6], h[7], 1.0 + h[8]};
  mat_mul(f, s, p);
}

// sigma = F S F^T / J (0 where J <= 0).
inline void cauchy(const double* h, const double* e, const Elastic& c, double keep, double* sigma) {
  double s[9], f[9], fs[9];
  hooke(e, c, s);
  for (double& value : s) value *= keep;
  deformation_from_gradient(h, f);
  const double j = f[0] * (f[4] * f[8] - f[5] * f[7]) - f[1] * (f[3] * f[8] - f[5] * f[6]) +
                   f[2] * (f[3] * f[7] - f[4] * f[6]);
  mat_mul(f, s, fs);
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k)
      sigma[3 * r + k] = j > 0.0 ? (fs[3 * r] * f[3 * k] + fs[3 * r + 1] * f[3 * k + 1] +
                                    fs[3 * r + 2] * f[3 * k + 2]) /
                                       j
                                 : 0.0;
}

inline constexpr StressLaw law{"svk", "St. Venant-Kirchhoff P = F S", &first_piola, &cauchy,
                               &hooke_energy_density};

} // namespace icepd::corr::svk
