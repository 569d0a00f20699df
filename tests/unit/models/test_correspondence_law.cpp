// The correspondence model's pointwise law (models/correspondence/law.hpp): the hand-written
// 3x3 forms against Eigen's textbook ones, and the registry: a law registered here only (a
// zero stress, a linear small-strain law) runs through the real term and passes and gives the
// analytic answer, with no change to the kernels.
#include "icepd/models/correspondence.hpp"
#include "icepd/models/correspondence/law_paper.hpp"
#include "icepd/models/correspondence/law_svk.hpp"
#include "icepd/run/solver.hpp"

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <random>
#include <string>

using namespace icepd;

namespace {

using M3 = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>;

M3 from(const double* a) {
  return Eigen::Map<const M3>(a);
}

double rel_diff(const M3& a, const M3& b) {
  return (a - b).norm() / std::max(b.norm(), 1e-300);
}

M3 sym_from6(const double* e) {
  M3 m;
  m << e[0], e[5], e[4], e[5], e[1], e[3], e[4], e[3], e[2];
  return m;
}

// A linear small-strain law: eps = sym(H), P = sigma = C:eps, W = 1/2 eps:C:eps. Registered in
// this test only.
void linear_strain(const double* h, double* eps6) {
  eps6[0] = h[0];
  eps6[1] = h[4];
  eps6[2] = h[8];
  eps6[3] = 0.5 * (h[5] + h[7]);
  eps6[4] = 0.5 * (h[2] + h[6]);
  eps6[5] = 0.5 * (h[1] + h[3]);
}
void linear_piola(const double* h, const double*, const corr::Elastic& c, double* p) {
  double eps[6];
  linear_strain(h, eps);
  corr::hooke(eps, c, p);
}
void linear_cauchy(const double* h, const double*, const corr::Elastic& c, double keep,
                   double* sigma) {
  double eps[6];
  linear_strain(h, eps);
  corr::hooke(eps, c, sigma);
  for (int k = 0; k < 9; ++k) sigma[k] *= keep;
}
double linear_energy(const double* h, const double*, const corr::Elastic& c) {
  double eps[6];
  linear_strain(h, eps);
  return corr::hooke_energy_density(nullptr, eps, c);
}
constexpr corr::StressLaw kLinearLaw{"linear", "P = C:sym(H) (test)", &linear_piola, &linear_cauchy,
                                     &linear_energy};

void zero_piola(const double*, const double*, const corr::Elastic&, double* p) {
  for (int k = 0; k < 9; ++k) p[k] = 0.0;
}
void zero_cauchy(const double*, const double*, const corr::Elastic&, double, double* sigma) {
  for (int k = 0; k < 9; ++k) sigma[k] = 0.0;
}
double zero_energy(const double*, const double*, const corr::Elastic&) {
  return 0.0;
}
constexpr corr::StressLaw kZeroLaw{"zero", "P = 0 (test)", &zero_piola, &zero_cauchy, &zero_energy};

// A 0.17 m cube of ice, one rank owning everything.
struct Cube {
  Scene scene;
  PointCloud cloud;
  std::unique_ptr<Domain> domain;
  std::unique_ptr<CorrespondenceTerm> term;
  explicit Cube(const std::string& stabilization) {
    char text[800];
    std::snprintf(text, sizeof text,
                  "name: law-unit\n"
                  "lattice: {spacing: 0.01, horizon_factor: 3.015}\n"
                  "materials:\n"
                  "  ice: {model: correspondence, density: 900, youngs_modulus: 1.2e8,\n"
                  "        poisson_ratio: 0.3, stress: paper, stabilization: %s}\n"
                  "bodies:\n"
                  "  - {name: block, material: ice, shape: {type: box, min: [0, 0, 0], "
                  "max: [0.17, 0.17, 0.17]}}\n"
                  "time: {steps: 1}\n",
                  stabilization.c_str());
    scene = parse_scene(text, "law-unit");
    cloud = discretize(scene);
    const std::vector<int> owner(static_cast<std::size_t>(cloud.size), 0);
    domain = std::make_unique<Domain>(MPI_COMM_SELF, scene, cloud, owner, std::vector<long>{});
    term = std::make_unique<CorrespondenceTerm>(scene, *domain, 0);
  }
  std::vector<double> force(const std::vector<double>& u, double& energy) {
    std::vector<double> f(u.size(), 0.0);
    ForceInput in;
    in.u = u.data();
    in.force = f.data();
    in.want_energy = true;
    term->add_forces(in);
    energy = in.energy;
    return f;
  }
};

// The point and all its neighbours have complete families: 7 layers or more from each face.
bool interior(const double* x) {
  for (int a = 0; a < 3; ++a)
    if (x[a] < 0.0749 || x[a] > 0.0951) return false;
  return true;
}

} // namespace

TEST(CorrespondenceLaw, HandWrittenFormsMatchEigenTextbookForms) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> d(-0.15, 0.15);
  const corr::Elastic c{69.2e6, 46.2e6};
  for (int t = 0; t < 200; ++t) {
    double h[9];
    for (double& v : h) v = d(rng);
    const M3 F = M3::Identity() + from(h);
    double e[6], s[9], p[9], sigma[9], inv[9];
    corr::green_from_gradient(h, e);
    const M3 E = 0.5 * (F.transpose() * F - M3::Identity());
    EXPECT_LT(rel_diff(sym_from6(e), E), 1e-13);
    corr::hooke(e, c, s);
    const M3 S = c.lambda * E.trace() * M3::Identity() + 2.0 * c.mu * E;
    EXPECT_LT(rel_diff(from(s), S), 1e-14);
    // Paper (Eq. 5): P = J sigma F^-T with sigma = C:E.
    corr::paper::first_piola(h, e, c, p);
    EXPECT_LT(rel_diff(from(p), F.determinant() * S * F.inverse().transpose()), 1e-12);
    // St. Venant-Kirchhoff: P = F S, sigma = F S F^T / J.
    corr::svk::first_piola(h, e, c, p);
    EXPECT_LT(rel_diff(from(p), F * S), 1e-13);
    corr::svk::cauchy(h, e, c, 0.5, sigma);
    EXPECT_LT(rel_diff(from(sigma), 0.5 * F * S * F.transpose() / F.determinant()), 1e-12);
    // The paper's energy W = 1/2 E:C:E.
    const double w = 0.5 * (S.array() * E.array()).sum();
    EXPECT_NEAR(corr::hooke_energy_density(h, e, c), w, 1e-13 * std::abs(w));
    // K^-1 and the stable-dt eigenvalue bound.
    const M3 K = F * F.transpose();
    EXPECT_GT(corr::invert(K.data(), inv), 0.0);
    EXPECT_LT(rel_diff(from(inv), K.inverse()), 1e-12);
    const double lmax = Eigen::SelfAdjointEigenSolver<M3>(K).eigenvalues().maxCoeff();
    EXPECT_NEAR(corr::max_symmetric_eigenvalue(K.data()), lmax, 1e-12 * lmax);
  }
}

TEST(CorrespondenceLaw, RegistryHasOneRowPerStressMeasure) {
  EXPECT_STREQ(corr::stress_law(StressMeasure::Paper).name, "paper");
  EXPECT_STREQ(corr::stress_law(StressMeasure::StVenantKirchhoff).name, "svk");
  {
    const corr::ScopedStressLaw zero(StressMeasure::Paper, kZeroLaw);
    EXPECT_STREQ(corr::stress_law(StressMeasure::Paper).name, "zero");
  }
  EXPECT_STREQ(corr::stress_law(StressMeasure::Paper).name, "paper");
}

// A zero-stress law through the real term: no force and no energy anywhere, for any u.
TEST(CorrespondenceLaw, ZeroStressLawGivesNoForce) {
  const corr::ScopedStressLaw zero(StressMeasure::Paper, kZeroLaw);
  Cube cube("{type: none}");
  EXPECT_NE(cube.term->describe().find("P = 0 (test)"), std::string::npos);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> d(-1e-4, 1e-4);
  std::vector<double> u(static_cast<std::size_t>(3 * cube.domain->n_local()));
  for (double& v : u) v = d(rng);
  double energy = -1.0;
  const std::vector<double> f = cube.force(u, energy);
  for (double v : f) ASSERT_EQ(v, 0.0);
  EXPECT_EQ(energy, 0.0);
}

// The linear law under u = H x: at every supported point the stress is C:sym(H) (H is exact
// for affine fields), interior points are in equilibrium and the energy is the analytic one;
// the paper's law differs at second order, so the check tells the laws apart.
TEST(CorrespondenceLaw, LinearLawGivesAnalyticStressThroughTheRealPasses) {
  const double h[9] = {2e-3, 4e-4, -6e-4, -2e-4, -1e-3, 8e-4, 4e-4, 2e-4, 1.4e-3};
  double eps[6], expected[9];
  linear_strain(h, eps);
  for (bool linear : {true, false}) {
    std::unique_ptr<corr::ScopedStressLaw> law;
    if (linear) law = std::make_unique<corr::ScopedStressLaw>(StressMeasure::Paper, kLinearLaw);
    Cube cube("{type: silling2017, coefficient: 0.1}");
    const Domain& d = *cube.domain;
    std::vector<double> u(static_cast<std::size_t>(3 * d.n_local()), 0.0);
    for (long i = 0; i < d.n_local(); ++i)
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) u[3 * i + a] += h[3 * a + b] * d.x[3 * i + b];
    double energy = 0.0;
    const std::vector<double> f = cube.force(u, energy);
    const Material& mat = cube.scene.materials[0];
    const corr::Elastic cm{mat.bulk_modulus() - 2.0 * mat.shear_modulus() / 3.0,
                           mat.shear_modulus()};
    corr::hooke(eps, cm, expected);
    double worst = 0.0, volume = 0.0, surface = 0.0, inner = 0.0;
    long inner_points = 0;
    for (long i = 0; i < d.n_owned; ++i) {
      double sigma[9];
      cube.term->cauchy_stress(i, sigma);
      worst = std::max(worst, rel_diff(from(sigma), from(expected)));
      volume += d.volume[i];
      const double mag = std::hypot(f[3 * i], f[3 * i + 1], f[3 * i + 2]);
      surface = std::max(surface, mag);
      if (interior(&d.x[3 * i])) {
        ++inner_points;
        inner = std::max(inner, mag);
      }
    }
    if (!linear) {
      EXPECT_GT(worst, 1e-5); // the paper's Green strain has the H^T H / 2 term
      continue;
    }
    EXPECT_LT(worst, 1e-11);
    EXPECT_EQ(inner_points, 27);
    EXPECT_GT(surface, 0.0);
    EXPECT_LT(inner, 1e-10 * surface);
    const double w = corr::hooke_energy_density(nullptr, eps, cm); // z = 0: no spring energy
    EXPECT_NEAR(energy, w * volume, 1e-10 * w * volume);
  }
}
