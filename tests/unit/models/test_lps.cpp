// LPS physics against independent answers: the dilatation of affine deformations (analytic),
// equilibrium of interior points under affine deformation (symmetry of the family), the energy
// density against linear elasticity 1/2 eps:C:eps, the time-step bound against the measured
// largest eigenvalue of the operator, bond breaking, and the thin-bar wave speed sqrt(E / rho).
#include "icepd/core/simd.hpp"
#include "icepd/models/lps.hpp"
#include "icepd/run/solver.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <memory>
#include <random>
#include <string>

using namespace icepd;

namespace {

constexpr double kDx = 0.01, kE = 1.2e8, kNu = 0.3, kRho = 900.0;

std::string block_scene(double side, const std::string& influence, const std::string& failure) {
  const std::string s = std::to_string(side);
  return "name: lps-unit\n"
         "lattice: {spacing: 0.01, horizon_factor: 3.015}\n"
         "materials:\n"
         "  ice: {model: lps, density: 900, youngs_modulus: 1.2e8, poisson_ratio: 0.3,\n"
         "        influence: " +
         influence + ", failure: " + failure +
         "}\n"
         "bodies:\n"
         "  - {name: block, material: ice, shape: {type: box, min: [0, 0, 0], max: [" +
         s + ", " + s + ", " + s +
         "]}}\n"
         "time: {steps: 1}\n";
}

// One rank owns everything: Domain + LpsTerm without a Solver, so tests drive u directly.
struct Block {
  Scene scene;
  PointCloud cloud;
  std::unique_ptr<Domain> domain;
  std::unique_ptr<LpsTerm> term;
  double side = 0.0;

  Block(double side_in, const std::string& influence = "constant",
        const std::string& failure = "{type: none}")
      : scene(parse_scene(block_scene(side_in, influence, failure), "lps-unit")), side(side_in) {
    cloud = discretize(scene);
    std::vector<int> owner(static_cast<std::size_t>(cloud.size), 0);
    domain = std::make_unique<Domain>(MPI_COMM_SELF, scene, cloud, owner, std::vector<long>{});
    term = std::make_unique<LpsTerm>(scene, *domain, 0);
  }
  long n() const { return domain->n_owned; }
  // Distance of point i from the nearest face of the block, counted in lattice layers of the
  // cell centres (0 for a surface point).
  double depth(long i) const {
    double d = 1e300;
    for (int a = 0; a < 3; ++a) {
      const double x = domain->x[3 * i + a];
      d = std::min({d, x - 0.5 * kDx, side - 0.5 * kDx - x});
    }
    return d;
  }
  // Force density for displacement u (3 per point).
  std::vector<double> force(const std::vector<double>& u, double* energy = nullptr) {
    std::vector<double> f(u.size(), 0.0);
    ForceInput in;
    in.u = u.data();
    in.force = f.data();
    in.want_energy = energy != nullptr;
    term->add_forces(in);
    if (energy) *energy = in.energy;
    return f;
  }
  std::vector<double> affine(const double h[3][3]) const {
    std::vector<double> u(static_cast<std::size_t>(3 * n()));
    for (long i = 0; i < n(); ++i)
      for (int a = 0; a < 3; ++a) {
        u[3 * i + a] = 0.0;
        for (int b = 0; b < 3; ++b) u[3 * i + a] += h[a][b] * domain->x[3 * i + b];
      }
    return u;
  }
};

double horizon() {
  return 3.015 * kDx;
}

} // namespace

// u = eps x stretches every bond by exactly eps |xi|, so theta = 3 eps at every point, surface
// points included (m and theta use the same family).
TEST(LpsDilatation, UniformDilatationEverywhere) {
  Block blk(0.08);
  const double eps = 1e-3;
  const double h[3][3] = {{eps, 0, 0}, {0, eps, 0}, {0, 0, eps}};
  blk.force(blk.affine(h));
  double worst = 0.0;
  for (long i = 0; i < blk.n(); ++i)
    worst = std::max(worst, std::abs(blk.term->dilatation()[i] - 3 * eps) / (3 * eps));
  EXPECT_LT(worst, 1e-10);
}

// General small affine map u = H x: at points whose family is complete and symmetric, the
// discrete second moment is isotropic (cubic lattice), so theta = tr H + O(|H|^2).
TEST(LpsDilatation, AffineTraceAtInteriorPoints) {
  Block blk(0.1);
  const double h[3][3] = {{2e-5, 3e-5, -1e-5}, {1e-5, -4e-5, 2e-5}, {0.5e-5, 1e-5, 5e-5}};
  const double trace = h[0][0] + h[1][1] + h[2][2], norm2 = 1e-8;
  blk.force(blk.affine(h));
  long interior = 0;
  double worst = 0.0, worst_surface = 0.0;
  for (long i = 0; i < blk.n(); ++i) {
    const double err = std::abs(blk.term->dilatation()[i] - trace);
    if (blk.depth(i) >= horizon()) {
      ++interior;
      worst = std::max(worst, err);
    } else if (blk.depth(i) < 0.5 * kDx) {
      worst_surface = std::max(worst_surface, err);
    }
  }
  ASSERT_GT(interior, 0);
  EXPECT_LT(worst, 10 * norm2); // second-order remainder only
  // Surface families are one-sided: the same check must fail there (the test discriminates).
  EXPECT_GT(worst_surface, 100 * norm2);
}

// Under any affine map, every bond xi has a partner -xi with the same extension and the
// coefficients of both ends are uniform at points 2 horizons deep, so the force cancels.
TEST(LpsForce, AffineDeformationZeroInteriorForce) {
  Block blk(0.16);
  const double h[3][3] = {{1e-4, 2e-5, 0}, {-3e-5, -2e-5, 4e-5}, {1e-5, 0, 6e-5}};
  const std::vector<double> f = blk.force(blk.affine(h));
  long interior = 0;
  double worst = 0.0, surface = 0.0;
  for (long i = 0; i < blk.n(); ++i) {
    const double mag = std::hypot(f[3 * i], f[3 * i + 1], f[3 * i + 2]);
    if (blk.depth(i) >= 2 * horizon()) {
      ++interior;
      worst = std::max(worst, mag);
    } else {
      surface = std::max(surface, mag);
    }
  }
  ASSERT_GT(interior, 0);
  std::printf("affine: max interior |f| = %.3e, max near-surface |f| = %.3e N/m^3\n", worst,
              surface);
  EXPECT_GT(surface, 0.0);
  EXPECT_LT(worst, 1e-8 * surface);
}

// Fourth moment of the bond directions of a complete constant-influence family on the unit
// cubic lattice, B = sum |xi|^2 Mx^2 My^2 / sum |xi|^2 (isotropic continuum: 1/15), from the
// integer lattice vectors alone (independent of the Domain and its bonds).
double lattice_moment_b(double horizon_factor) {
  const int r = static_cast<int>(std::ceil(horizon_factor));
  double m = 0.0, b = 0.0;
  for (int i = -r; i <= r; ++i)
    for (int j = -r; j <= r; ++j)
      for (int k = -r; k <= r; ++k) {
        const double l2 = i * i + j * j + k * k;
        if (l2 == 0 || l2 > horizon_factor * horizon_factor * (1 + 1e-9)) continue;
        m += l2;
        b += static_cast<double>(i * i) * (j * j) / l2;
      }
  return b / m;
}

// Energy density at interior points against linear elasticity, W = lambda/2 (tr eps)^2 +
// mu eps:eps (nu = 0.3), for several strain states small enough (1e-6) that the geometric
// nonlinearity is below 1e-5. Linearised LPS at a complete family gives exactly the volumetric
// part (isotropic 2nd moment) and a deviatoric part mu [(1 + d_n) sum dev_ii^2 + (1 + d_s)
// sum_{i != j} eps_ij^2] with d_s = 15 B - 1, d_n = -1.5 d_s from the lattice's 4th moment B
// (cubic, not isotropic; d_s = 0.110 at delta = 3.015 dx). Checked: the code against that
// prediction within 1e-5 of W, and against Hooke: dilatation within 1e-5, any state within
// 1.5 |d_s| (the most the lattice anisotropy allows). The summed energy must equal the term's.
TEST(LpsEnergy, InteriorEnergyDensityMatchesHooke) {
  Block blk(0.1);
  const double k = kE / (3 * (1 - 2 * kNu)), mu = kE / (2 * (1 + kNu)), lambda = k - 2 * mu / 3;
  const double b_moment = lattice_moment_b(3.015), d_s = 15 * b_moment - 1, d_n = -1.5 * d_s;
  std::printf("lattice 4th moment: 15 B - 1 = %.4f\n", d_s);
  struct State {
    const char* name;
    double eps[3][3];
  };
  const double a = 1e-6;
  const State states[] = {
      {"dilatation", {{a, 0, 0}, {0, a, 0}, {0, 0, a}}},
      {"uniaxial x", {{a, 0, 0}, {0, 0, 0}, {0, 0, 0}}},
      {"uniaxial, Poisson-contracted", {{a, 0, 0}, {0, -kNu * a, 0}, {0, 0, -kNu * a}}},
      {"shear xy", {{0, a, 0}, {a, 0, 0}, {0, 0, 0}}},
      {"shear yz + xz", {{0, 0, 0.5 * a}, {0, 0, a}, {0.5 * a, a, 0}}},
      {"general",
       {{a, 0.3 * a, -0.2 * a}, {0.3 * a, -0.5 * a, 0.4 * a}, {-0.2 * a, 0.4 * a, 0.7 * a}}},
  };
  for (const State& s : states) {
    const double tr = s.eps[0][0] + s.eps[1][1] + s.eps[2][2];
    double dd = 0, dev_normal = 0, shear = 0;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) {
        dd += s.eps[i][j] * s.eps[i][j];
        if (i == j)
          dev_normal += (s.eps[i][i] - tr / 3) * (s.eps[i][i] - tr / 3);
        else
          shear += s.eps[i][j] * s.eps[i][j];
      }
    const double hooke = 0.5 * lambda * tr * tr + mu * dd;
    const double lattice = 0.5 * k * tr * tr + mu * ((1 + d_n) * dev_normal + (1 + d_s) * shear);
    double total = 0.0;
    blk.force(blk.affine(s.eps), &total);
    std::vector<double> w;
    blk.term->energy_density(w);
    double worst_lattice = 0.0, worst_hooke = 0.0, sum = 0.0;
    long interior = 0;
    for (long i = 0; i < blk.n(); ++i) {
      sum += w[i] * blk.domain->volume[i];
      if (blk.depth(i) < horizon()) continue;
      ++interior;
      worst_lattice = std::max(worst_lattice, std::abs(w[i] - lattice) / hooke);
      worst_hooke = std::max(worst_hooke, std::abs(w[i] - hooke) / hooke);
    }
    std::printf("%-30s max |W/W_hooke - 1| = %.3e, vs lattice prediction %.2e (%ld points)\n",
                s.name, worst_hooke, worst_lattice, interior);
    ASSERT_GT(interior, 0);
    EXPECT_LT(worst_lattice, 1e-5) << s.name;
    const bool dilatation_only = dev_normal == 0 && shear == 0;
    EXPECT_LT(worst_hooke, dilatation_only ? 1e-5 : 1.5 * std::abs(d_s)) << s.name;
    EXPECT_NEAR(sum, total, 1e-12 * total) << s.name;
  }
}

namespace {

double max_abs(const std::vector<double>& v) {
  double m = 0.0;
  for (double x : v) {
    if (!std::isfinite(x)) return std::numeric_limits<double>::infinity(); // blown up
    m = std::max(m, std::abs(x));
  }
  return m;
}

// Leapfrog (kick-drift, as the solver's symplectic Euler) from displacement u0 at rest;
// returns max |u| after `steps` steps relative to max |u0|.
double leapfrog_growth(Block& blk, std::vector<double> u, double dt, int steps) {
  const double u0 = max_abs(u);
  std::vector<double> v(u.size(), 0.0);
  for (int s = 0; s < steps; ++s) {
    const std::vector<double> f = blk.force(u);
    for (std::size_t c = 0; c < u.size(); ++c) {
      v[c] += dt * f[c] / kRho;
      u[c] += dt * v[c];
    }
  }
  return max_abs(u) / u0;
}

} // namespace

// The bound of stable_dt() against the measured critical step 2 / sqrt(lambda_max) of the
// linearised operator (power iteration on a free 6^3 block): it must not exceed it (Gershgorin
// is rigorous) and should not be far below (measured ratio printed; accepted >= 0.3). Then the
// dynamics: 0.9 x stable_dt stays bounded over 3000 steps from a random field, while 1.1 x the
// measured critical step blows up (so the stability check can fail).
TEST(LpsStableDt, BoundBelowMeasuredCriticalStep) {
  Block blk(0.06);
  const double amp = 1e-9;
  std::mt19937 gen(7);
  std::uniform_real_distribution<double> uni(-1.0, 1.0);
  std::vector<double> u(static_cast<std::size_t>(3 * blk.n()));
  for (double& c : u) c = amp * uni(gen);
  const std::vector<double> random_field = u;
  double lambda = 0.0;
  for (int it = 0; it < 600; ++it) {
    const std::vector<double> f = blk.force(u);
    double uu = 0.0, uf = 0.0;
    for (std::size_t c = 0; c < u.size(); ++c) {
      uu += u[c] * u[c];
      uf += -u[c] * f[c] / kRho;
    }
    lambda = uf / uu;
    const double scale = amp / max_abs(f);
    for (std::size_t c = 0; c < u.size(); ++c) u[c] = -f[c] * scale;
  }
  const double critical = 2.0 / std::sqrt(lambda), bound = blk.term->stable_dt();
  std::printf("stable_dt = %.4e s, measured critical step = %.4e s, ratio %.3f\n", bound, critical,
              bound / critical);
  EXPECT_LE(bound, critical);
  EXPECT_GE(bound, 0.3 * critical);
  const double stable_growth = leapfrog_growth(blk, random_field, 0.9 * bound, 3000);
  const double unstable_growth = leapfrog_growth(blk, random_field, 1.1 * critical, 200);
  std::printf("growth of max|u|: %.3g at 0.9 x stable_dt, %.3g at 1.1 x critical\n", stable_growth,
              unstable_growth);
  EXPECT_LT(stable_growth, 10.0);
  EXPECT_GT(unstable_growth, 1e3);
}

// Every bond whose stretch exceeds s_c breaks, both copies together, and no other does.
TEST(LpsFailure, CriticalStretchBreaksExactlyTheOverstretchedBonds) {
  const double sc = 1e-3;
  Block blk(0.06, "constant", "{type: critical_stretch, critical_stretch: 0.001}");
  // Bond stretch under u = H x is |(I + H) M| - 1: x stretched 1.5 s_c, y 0.5 s_c.
  const double h[3][3] = {{1.5 * sc, 0, 0}, {0, 0.5 * sc, 0}, {0, 0, 0}};
  blk.force(blk.affine(h));
  const Domain& d = *blk.domain;
  long broken = 0, wrong = 0, asymmetric = 0;
  for (long i = 0; i < d.n_owned; ++i)
    for (long b = d.bond_offset[i]; b < d.bond_offset[i + 1]; ++b) {
      const long j = d.bond_neighbor[b];
      double m[3], stretched = 0.0;
      for (int a = 0; a < 3; ++a) m[a] = (d.x[3 * j + a] - d.x[3 * i + a]) / d.bond_length(b);
      for (int a = 0; a < 3; ++a) stretched += std::pow(m[a] * (1 + h[a][a]), 2);
      const bool expect_broken = std::sqrt(stretched) - 1 > sc;
      broken += d.bond_intact[b] ? 0 : 1;
      wrong += (d.bond_intact[b] == 0) != expect_broken ? 1 : 0;
      for (long c = d.bond_offset[j]; c < d.bond_offset[j + 1]; ++c)
        if (d.bond_neighbor[c] == i && d.bond_intact[c] != d.bond_intact[b]) ++asymmetric;
    }
  EXPECT_GT(broken, 0);
  EXPECT_EQ(wrong, 0);
  EXPECT_EQ(asymmetric, 0);
}

// The AVX-512 passes against the scalar passes on the same deformed block, bitwise: force,
// dilatation, broken bonds, dissipation and energy, over two evaluations (the second sees the
// bonds the first broke). The displacement is an affine stretch plus a pseudo-random field, so
// stretches spread over the failure threshold and bonds break at scattered lanes.
TEST(LpsVectorKernel, BitwiseEqualToScalarPasses) {
  // gaussian: w V gathered per class; constant: the uniform-weight path.
  for (const char* influence : {"gaussian", "constant"}) {
    SCOPED_TRACE(influence);
    const Scene scene = parse_scene(
        block_scene(0.08, influence, "{type: critical_stretch, critical_stretch: 0.002}"), "lps");
    const PointCloud cloud = discretize(scene);
    const std::vector<int> owner(static_cast<std::size_t>(cloud.size), 0);
    Domain dv(MPI_COMM_SELF, scene, cloud, owner, {}), ds(MPI_COMM_SELF, scene, cloud, owner, {});
    LpsTerm vec(scene, dv, 0);
    const auto scalar_term = [&] {
      const ScopedKernelPath path(KernelPath::Scalar);
      return std::make_unique<LpsTerm>(scene, ds, 0);
    };
    const std::unique_ptr<LpsTerm> scalar_ptr = scalar_term();
    LpsTerm& scalar = *scalar_ptr;
    if (!vec.vector_kernel()) GTEST_SKIP() << "no AVX-512 on this CPU: only the scalar passes";
    ASSERT_FALSE(scalar.vector_kernel());
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> jitter(-1.5e-5, 1.5e-5);
    std::vector<double> u(static_cast<std::size_t>(3 * dv.n_local()));
    for (long i = 0; i < dv.n_local(); ++i) {
      u[3 * i] = 2.2e-3 * dv.x[3 * i] + jitter(rng);
      u[3 * i + 1] = -0.5e-3 * dv.x[3 * i + 1] + jitter(rng);
      u[3 * i + 2] = jitter(rng);
    }
    for (int pass = 0; pass < 2; ++pass) {
      for (bool energy : {false, true}) {
        std::vector<double> fv(u.size(), 0.0), fs(u.size(), 0.0);
        ForceInput iv, is;
        iv.u = is.u = u.data();
        iv.force = fv.data();
        is.force = fs.data();
        iv.want_energy = is.want_energy = energy;
        vec.add_forces(iv);
        scalar.add_forces(is);
        EXPECT_EQ(0, std::memcmp(fv.data(), fs.data(), fv.size() * sizeof(double)));
        EXPECT_EQ(0, std::memcmp(vec.dilatation().data(), scalar.dilatation().data(),
                                 vec.dilatation().size() * sizeof(double)));
        EXPECT_EQ(iv.energy, is.energy);
      }
      EXPECT_EQ(dv.bond_intact, ds.bond_intact);
      EXPECT_EQ(vec.dissipated_energy(), scalar.dissipated_energy());
    }
    long broken = 0;
    for (std::uint8_t f : dv.bond_intact) broken += f ? 0 : 1;
    EXPECT_GT(broken, 100); // the failure path was exercised
    EXPECT_LT(broken, dv.n_bonds() / 2);
    EXPECT_GT(vec.dissipated_energy(), 0.0);
  }
}

// Domain's 1-byte length classes hold, for every bond, the length computed from the reference
// positions; an irregular cloud (more than 256 distinct lengths) keeps one double per bond.
TEST(DomainBondLengths, ClassedOnLatticeExactAndUnclassedWhenIrregular) {
  const Scene scene = parse_scene(block_scene(0.06, "constant", "{type: none}"), "lps");
  PointCloud cloud = discretize(scene);
  const std::vector<int> owner(static_cast<std::size_t>(cloud.size), 0);
  const auto check_lengths = [](const Domain& d) {
    long wrong = 0;
    for (long i = 0; i < d.n_owned; ++i)
      for (long b = d.bond_offset[i]; b < d.bond_offset[i + 1]; ++b) {
        const long j = d.bond_neighbor[b];
        const double d0 = d.x[3 * j] - d.x[3 * i], d1 = d.x[3 * j + 1] - d.x[3 * i + 1],
                     d2 = d.x[3 * j + 2] - d.x[3 * i + 2];
        wrong += d.bond_length(b) == std::sqrt(std::fma(d2, d2, std::fma(d0, d0, d1 * d1))) ? 0 : 1;
      }
    return wrong;
  };
  {
    Domain d(MPI_COMM_SELF, scene, cloud, owner, {});
    EXPECT_TRUE(d.bond_lengths_classed());
    EXPECT_LE(d.length_table.size(), 256u);
    EXPECT_TRUE(std::is_sorted(d.length_table.begin(), d.length_table.end()));
    EXPECT_EQ(check_lengths(d), 0);
    EXPECT_EQ(d.bytes_per_bond(), 6.0);
  }
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> jitter(-1e-4, 1e-4);
  for (double& p : cloud.position) p += jitter(rng);
  Domain d(MPI_COMM_SELF, scene, cloud, owner, {});
  EXPECT_FALSE(d.bond_lengths_classed());
  EXPECT_EQ(d.bond_length_unclassed.size(), static_cast<std::size_t>(d.n_bonds()));
  EXPECT_EQ(check_lengths(d), 0);
  EXPECT_EQ(d.bytes_per_bond(), 13.0);
  LpsTerm term(scene, d, 0);
  EXPECT_FALSE(term.vector_kernel());
}

// Thin bar fixed at x = 0 with uniform initial velocity v0: the unloading wave from the fixed
// end reflects at the free end at t = L / c, where the free end's velocity turns from +v0 to
// -v0. Expected: the thin-bar speed c0 = sqrt(E / rho). The discretized LPS deviates from it in
// two known ways of opposite sign: the cubic lattice's 4th moment makes the interior's E_100 =
// 9 k mu' / (3k + mu') (mu' = mu (1 + d_n), see the energy test) 7.6 % below E at
// delta = 3.015 dx (c -3.8 %), and the truncated families of the free lateral surfaces of a
// 10 x 10 section stiffen it. Accepted within 5 % of c0 (measured -3 %); the plane-wave speed
// sqrt((lambda + 2 mu) / rho) = 1.16 c0 must be excluded.
TEST(LpsWave, ThinBarWaveSpeed) {
  const std::string text = "name: lps-bar\n"
                           "lattice: {spacing: 0.01, horizon_factor: 3.015}\n"
                           "materials:\n"
                           "  ice: {model: lps, density: 900, youngs_modulus: 1.2e8, "
                           "poisson_ratio: 0.3}\n"
                           "bodies:\n"
                           "  - {name: bar, material: ice, shape: {type: box, min: [0, 0, 0], "
                           "max: [1.0, 0.1, 0.1]}, initial_velocity: [0.1, 0, 0]}\n"
                           "boundaries:\n"
                           "  - {name: clamp, body: bar, type: fixed, region: {type: edges, "
                           "sides: [xmin], layers: 1}}\n"
                           "time: {steps: 100000, safety_factor: 0.9}\n";
  Solver solver(MPI_COMM_SELF, parse_scene(text, "lps-bar"));
  const PointCloud& cloud = solver.cloud();
  std::vector<long> free_end;
  for (long p = 0; p < cloud.size; ++p)
    if (cloud.x(p)[0] > 0.99) free_end.push_back(p);
  const auto end_velocity = [&]() {
    const std::vector<double> v = solver.gather_natural("velocity");
    double s = 0.0;
    for (long p : free_end) s += v[3 * p];
    return s / static_cast<double>(free_end.size());
  };
  const double k = kE / (3 * (1 - 2 * kNu)), mu = kE / (2 * (1 + kNu));
  const double c_expected = std::sqrt(kE / kRho), c_plane = std::sqrt((k + 4 * mu / 3) / kRho);
  const double length = 0.995 - 0.005; // fixed layer to free layer
  double t_prev = 0.0, v_prev = end_velocity(), t_cross = -1.0;
  while (solver.dt() * static_cast<double>(solver.force_evaluations()) < 3 * length / c_expected) {
    solver.advance(1);
    const double t = t_prev + solver.dt(), v = end_velocity();
    if (v_prev > 0 && v <= 0) {
      t_cross = t_prev + solver.dt() * v_prev / (v_prev - v);
      break;
    }
    t_prev = t;
    v_prev = v;
  }
  ASSERT_GT(t_cross, 0.0);
  const double c = length / t_cross;
  std::printf("bar: c = %.1f m/s, sqrt(E/rho) = %.1f, rel. error %.3f (plane wave %.1f)\n", c,
              c_expected, c / c_expected - 1, c_plane);
  EXPECT_NEAR(c / c_expected, 1.0, 0.05);
  EXPECT_LT(c, 0.95 * c_plane);
}
