// PMB physics against independent answers: energy conservation of the symplectic integrators
// and the longitudinal wave speed.
#include "icepd/run/solver.hpp"
#include "scenes.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

using namespace icepd;

namespace {

// Free 6x6x6 block with a smooth, non-uniform initial velocity (no net momentum); dt at half the
// stable limit. Returns the max relative deviation of the total energy over 10^4 steps and the
// drift (mean of the last tenth minus the mean of the first tenth, relative).
struct EnergyResult {
  double max_rel = 0.0, drift_rel = 0.0;
};

EnergyResult energy_run(const std::string& integrator, double safety) {
  Scene scene =
      parse_scene(test_scenes::pmb_box(0.06, 0.06, 0.06, 0.01, 3.015, 10000, "{type: none}",
                                       ", safety_factor: " + std::to_string(safety) +
                                           ", integrator: " + integrator),
                  "energy");
  Solver solver(MPI_COMM_SELF, scene);
  // Set a velocity field: v = A sin(pi x / L) e_x + A cos(pi y / L) e_z (mean removed).
  Domain& d = solver.domain();
  // Scenes give uniform initial velocities only; impose the field on the state directly.
  double* v = const_cast<double*>(solver.velocity());
  double mean[3] = {0, 0, 0};
  for (long i = 0; i < d.n_owned; ++i) {
    const double* x = &d.x[3 * i];
    v[3 * i] = 2.0 * std::sin(std::numbers::pi * x[0] / 0.06);
    v[3 * i + 1] = 0.0;
    v[3 * i + 2] = 2.0 * std::cos(std::numbers::pi * x[1] / 0.06);
    for (int c = 0; c < 3; ++c) mean[c] += v[3 * i + c] / static_cast<double>(d.n_owned);
  }
  for (long i = 0; i < d.n_owned; ++i)
    for (int c = 0; c < 3; ++c) v[3 * i + c] -= mean[c];
  solver.restore_state();
  const double e0 = solver.kinetic_energy() + solver.strain_energy();
  std::vector<double> energies;
  for (int k = 0; k < 100; ++k) {
    solver.advance(100);
    energies.push_back(solver.kinetic_energy() + solver.strain_energy());
  }
  EnergyResult r;
  for (double e : energies) r.max_rel = std::max(r.max_rel, std::abs(e - e0) / e0);
  double first = 0, last = 0;
  for (int k = 0; k < 10; ++k) {
    first += energies[k] / 10;
    last += energies[90 + k] / 10;
  }
  r.drift_rel = std::abs(last - first) / e0;
  return r;
}

} // namespace

// Bounds at dt = 0.5 x the Eq. 16 limit over 10^4 steps: symplectic Euler's energy error
// oscillates at O(dt) without drift, within 5 % (measured 3.9e-2), drift under 0.2 %; velocity
// Verlet within 1 % (measured 5.1e-3), drift under 0.05 %. Halving dt must shrink the error by
// the integrator's order: ~2 for symplectic Euler, ~4 for Verlet (accepted 1.6-2.5, 3-5).
static void check_energy(const std::string& integrator, double max_rel, double max_drift,
                         double ratio_lo, double ratio_hi) {
  const EnergyResult coarse = energy_run(integrator, 0.5);
  const EnergyResult fine = energy_run(integrator, 0.25);
  std::printf("%s: max |dE|/E0 = %.3e (dt/2: %.3e), drift = %.3e\n", integrator.c_str(),
              coarse.max_rel, fine.max_rel, coarse.drift_rel);
  EXPECT_LT(coarse.max_rel, max_rel);
  EXPECT_LT(coarse.drift_rel, max_drift);
  const double ratio = coarse.max_rel / fine.max_rel;
  EXPECT_GT(ratio, ratio_lo);
  EXPECT_LT(ratio, ratio_hi);
}

TEST(PmbEnergy, SymplecticEulerBoundedFirstOrder) {
  check_energy("symplectic_euler", 0.05, 0.002, 1.6, 2.5);
}

TEST(PmbEnergy, VelocityVerletBoundedSecondOrder) {
  check_energy("velocity_verlet", 0.01, 0.0005, 3.0, 5.0);
}

namespace {

// Arrival time of the forward pulse's peak at probe x = xp on the block's centre line:
// parabolic interpolation of the sampled peak of v_x there.
struct Probe {
  std::vector<long> points;
  std::vector<double> t, v;
};

double peak_time(const Probe& p) {
  std::size_t k = 0;
  for (std::size_t i = 1; i < p.v.size(); ++i)
    if (p.v[i] > p.v[k]) k = i;
  if (k == 0 || k + 1 >= p.v.size()) return p.t[k];
  const double a = p.v[k - 1], b = p.v[k], c = p.v[k + 1];
  const double shift = 0.5 * (a - c) / (a - 2 * b + c);
  return p.t[k] + shift * (p.t[k + 1] - p.t[k]);
}

} // namespace

// A Gaussian velocity pulse in the interior of a wide block travels as a plane P-wave at
// c_P = sqrt((lambda + 2 mu)/rho) = sqrt(1.2 E / rho) for PMB's nu = 1/4 (400 m/s here),
// until release waves from the free sides reach the centre line (the block is wide enough that
// they arrive after the second probe). Measured between two probes on the centre line:
// -0.6 % (the lattice's own long-wave speed, sum of V xi_x^4/|xi|^3, is +1.8 %; the pulse,
// 5 dx wide, is slowed by dispersion). Tolerance 3 %. Lengths are in units of dx = 0.02 m
// to keep the test at ~10^4 points; the answer does not depend on dx.
TEST(PmbWave, PlaneWaveTravelsAtPWaveSpeed) {
  const double dx = 0.02, width = 5 * dx, x0 = 15 * dx, probe1 = 25.5 * dx, probe2 = 35.5 * dx;
  const double side = 40 * dx;
  Scene scene = parse_scene(test_scenes::pmb_box(50 * dx, side, side, dx, 3.015, 1, "{type: none}",
                                                 ", safety_factor: 0.5"),
                            "wave");
  Solver solver(MPI_COMM_SELF, scene);
  Domain& d = solver.domain();
  double* v = const_cast<double*>(solver.velocity());
  Probe p1, p2;
  for (long i = 0; i < d.n_owned; ++i) {
    const double* x = &d.x[3 * i];
    v[3 * i] = 0.01 * std::exp(-std::pow((x[0] - x0) / width, 2));
    const bool centre =
        std::abs(x[1] - side / 2) < 0.6 * dx && std::abs(x[2] - side / 2) < 0.6 * dx;
    if (centre && std::abs(x[0] - probe1) < 0.25 * dx) p1.points.push_back(i);
    if (centre && std::abs(x[0] - probe2) < 0.25 * dx) p2.points.push_back(i);
  }
  solver.restore_state();
  ASSERT_EQ(p1.points.size(), 4u);
  ASSERT_EQ(p2.points.size(), 4u);
  const double c_expected = std::sqrt(1.2 * 120e6 / 900.0);
  const long steps = static_cast<long>(std::ceil(1.6 * (probe2 - x0) / c_expected / solver.dt()));
  for (long s = 1; s <= steps; ++s) {
    solver.advance(1);
    const double* vel = solver.velocity();
    for (Probe* p : {&p1, &p2}) {
      double sum = 0;
      for (long i : p->points) sum += vel[3 * i];
      p->t.push_back(static_cast<double>(s) * solver.dt());
      p->v.push_back(sum / 4.0);
    }
    solver.restore_state();
  }
  const double speed = (probe2 - probe1) / (peak_time(p2) - peak_time(p1));
  std::printf("P-wave speed: measured %.2f m/s, analytic %.2f m/s (%.2f %%)\n", speed, c_expected,
              100.0 * (speed / c_expected - 1.0));
  EXPECT_NEAR(speed / c_expected, 1.0, 0.03);
}
