// Broken bonds in compression (failure.broken_bonds: compression): a broken bond pushes its
// ends apart as a PMB bond (force c s V_j along the bond for s < 0), never pulls, its force is
// minus the gradient of its stored energy, and a bond that breaks already compressed books its
// starting energy as negative dissipation.
#include "correspondence_block.hpp"

#include "icepd/models/broken_bonds.hpp"

using namespace icepd;
using namespace corr_test;

namespace {

Options with_compression() {
  Options o;
  o.lx = o.ly = o.lz = 0.08;
  o.formulation = "bond_level";
  o.failure = "{type: equivalent_strain, critical_equivalent_strain: 0.0325, "
              "broken_bonds: compression}";
  return o;
}

void break_all(Domain& d) {
  std::fill(d.bond_intact.begin(), d.bond_intact.end(), std::uint8_t{0});
}

struct Evaluation {
  std::vector<double> force;
  double energy = 0.0;
};

Evaluation evaluate(BrokenBondCompressionTerm& term, const std::vector<double>& u) {
  Evaluation e;
  e.force.assign(u.size(), 0.0);
  ForceInput in;
  in.u = u.data();
  in.force = e.force.data();
  in.want_energy = true;
  term.add_forces(in);
  e.energy = in.energy;
  return e;
}

} // namespace

// Uniform compression of a fully broken block: every bond has s = -1e-3, so the stored energy is
// sum over bond sides of 1/4 c s^2 |xi| V_i V_j (summed here from the lattice), the interior is
// in equilibrium, and uniform tension gives no force and no energy.
TEST(BrokenBondCompression, CompressionOnlyPmbSprings) {
  Block blk(with_compression());
  Domain& d = *blk.domain;
  break_all(d);
  BrokenBondCompressionTerm term(blk.scene, d, 0);
  const double e = -1e-3, h[9] = {e, 0, 0, 0, e, 0, 0, 0, e};
  const double k = 1.2e8 / (3 * (1 - 2 * 0.3)), delta = 3.015 * kDx;
  const double c = 18 * k / (std::numbers::pi * std::pow(delta, 4));
  double expected = 0.0;
  for (long i = 0; i < blk.n(); ++i)
    for (long b = d.bond_offset[i]; b < d.bond_offset[i + 1]; ++b) {
      const double s = std::sqrt(1 + 2 * e + e * e) - 1; // |(1 + e) xi| / |xi| - 1
      expected += 0.25 * c * s * s * d.bond_length(b) * std::pow(kDx, 6);
    }
  const Evaluation squeezed = evaluate(term, blk.affine(h));
  EXPECT_NEAR(squeezed.energy, expected, 1e-9 * expected);
  double interior = 0.0, surface = 0.0;
  for (long i = 0; i < blk.n(); ++i) {
    const double f = norm3(&squeezed.force[3 * i]);
    if (blk.depth(i) >= 3) interior = std::max(interior, f);
    if (blk.depth(i) == 0) surface = std::max(surface, f);
  }
  ASSERT_GT(surface, 0.0);
  EXPECT_LT(interior, 1e-9 * surface);
  // Surface points are pushed outwards (away from the block's centre).
  for (long i = 0; i < blk.n(); ++i)
    if (blk.depth(i) == 0) {
      double out = 0.0;
      for (int a = 0; a < 3; ++a) out += squeezed.force[3 * i + a] * (blk.x(i)[a] - 0.5 * 0.08);
      EXPECT_GT(out, 0.0);
    }
  const double stretch[9] = {-e, 0, 0, 0, -e, 0, 0, 0, -e};
  const Evaluation pulled = evaluate(term, blk.affine(stretch));
  EXPECT_EQ(pulled.energy, 0.0);
  for (double f : pulled.force) EXPECT_EQ(f, 0.0);
}

// f_i = -(1/V_i) dE/du_i by central differences, on a compressed, rough state.
TEST(BrokenBondCompression, ForceIsMinusTheEnergyGradient) {
  Block blk(with_compression());
  Domain& d = *blk.domain;
  break_all(d);
  BrokenBondCompressionTerm term(blk.scene, d, 0);
  const double h[9] = {-2e-3, 0, 0, 0, -1e-3, 0, 0, 0, -1.5e-3};
  std::vector<double> u = blk.affine(h);
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> uni(-1.0, 1.0);
  for (double& v : u) v += 2e-5 * uni(rng);
  const Evaluation at = evaluate(term, u);
  double scale = 0.0, worst = 0.0;
  for (long i = 0; i < blk.n(); ++i) scale = std::max(scale, norm3(&at.force[3 * i]));
  std::uniform_int_distribution<long> pick(0, blk.n() - 1);
  for (int trial = 0; trial < 12; ++trial) {
    const long i = pick(rng);
    const int a = trial % 3;
    const double du = 1e-8;
    std::vector<double> up = u, down = u;
    up[3 * i + a] += du;
    down[3 * i + a] -= du;
    const double grad = (evaluate(term, up).energy - evaluate(term, down).energy) / (2 * du);
    worst = std::max(worst, std::abs(at.force[3 * i + a] + grad / d.volume[i]));
  }
  std::printf("broken-bond compression force vs -dE/du: worst %.3g of max |f| %.3g\n", worst,
              scale);
  EXPECT_LT(worst, 1e-5 * scale);
}

// A bond that breaks while compressed brings its spring energy with it: booked once, as
// negative dissipation; bonds already broken before the term saw them are not "fresh".
TEST(BrokenBondCompression, BondBrokenCompressedBooksItsStartingEnergy) {
  Block blk(with_compression());
  Domain& d = *blk.domain;
  BrokenBondCompressionTerm term(blk.scene, d, 0);
  const double e = -1e-3, h[9] = {e, 0, 0, 0, e, 0, 0, 0, e};
  const std::vector<double> u = blk.affine(h);
  EXPECT_EQ(evaluate(term, u).energy, 0.0); // all intact: nothing
  break_all(d);                             // as a failure pass would, under load
  const Evaluation first = evaluate(term, u);
  EXPECT_GT(first.energy, 0.0);
  EXPECT_NEAR(term.dissipated_energy(), -first.energy, 1e-12 * first.energy);
  evaluate(term, u);
  EXPECT_NEAR(term.dissipated_energy(), -first.energy, 1e-12 * first.energy) << "booked once";
  BrokenBondCompressionTerm restarted(blk.scene, d, 0); // broken before it existed
  evaluate(restarted, u);
  EXPECT_EQ(restarted.dissipated_energy(), 0.0);
}

namespace {

// Two points one dx apart along x, their bonds broken: a head-on collision through one
// compressed broken bond, integrated with symplectic Euler (v += dt f / rho; u += dt v) at a
// step far below the contact time. Returns the separation speed over the approach speed, and
// the initial kinetic energy, the final one and the dashpots' booked dissipation.
struct Collision {
  double restitution = 0.0, ke0 = 0.0, ke1 = 0.0, dissipated = 0.0;
};

Collision collide(double restitution) {
  Options o = with_compression();
  o.lx = 2 * kDx;
  o.ly = o.lz = kDx;
  char failure[200];
  std::snprintf(failure, sizeof failure,
                "{type: equivalent_strain, critical_equivalent_strain: 0.0325, "
                "broken_bonds: compression, restitution: %.17g}",
                restitution);
  o.failure = failure;
  Block blk(o);
  Domain& d = *blk.domain;
  EXPECT_EQ(blk.n(), 2);
  break_all(d);
  BrokenBondCompressionTerm term(blk.scene, d, 0);
  const double v0 = 0.5, rho = o.density, vol = d.volume[0];
  std::vector<double> u(6, 0.0), v = {v0, 0, 0, -v0, 0, 0}, f(6, 0.0);
  // Contact time pi / omega of the pair spring k = c V^2 / dx with reduced mass rho V / 2.
  const double dt = term.stable_dt() / 4000.0;
  Collision c;
  c.ke0 = 0.5 * rho * vol * 2 * v0 * v0;
  double t = 0.0;
  for (int step = 0; step < 400000; ++step) {
    std::fill(f.begin(), f.end(), 0.0);
    ForceInput in;
    in.time = t;
    in.u = u.data();
    in.v = v.data();
    in.force = f.data();
    term.add_forces(in);
    for (int k = 0; k < 6; ++k) v[k] += dt * f[k] / rho;
    for (int k = 0; k < 6; ++k) u[k] += dt * v[k];
    t += dt;
    if (u[0] - u[3] < 0.0 && v[3] - v[0] > 0.0) break; // apart again and separating
  }
  c.restitution = (v[3] - v[0]) / (2 * v0);
  c.ke1 = 0.5 * rho * vol * (v[0] * v[0] + v[3] * v[3]);
  c.dissipated = term.dissipated_energy();
  return c;
}

} // namespace

// The dashpot is sized so that two points colliding through one broken bond rebound with the
// coefficient of restitution the scene gives (the linear spring-dashpot's e = exp(-zeta pi /
// sqrt(1 - zeta^2)) inverted), and what the rebound lacks in kinetic energy is booked as
// dissipation. e = 1 is the conservative spring.
TEST(BrokenBondCompression, DashpotGivesTheRestitution) {
  for (double e : {1.0, 0.65, 0.3, 0.08}) {
    const Collision c = collide(e);
    std::printf("restitution %.2f: measured %.5f, KE %.4g -> %.4g J, dissipated %.4g J\n", e,
                c.restitution, c.ke0, c.ke1, c.dissipated);
    EXPECT_NEAR(c.restitution, e, 2e-3 * e);
    EXPECT_NEAR(c.ke1 + c.dissipated, c.ke0, 1e-3 * c.ke0);
    if (e < 1.0) EXPECT_GT(c.dissipated, 0.5 * (1 - e * e) * c.ke0);
  }
  EXPECT_NEAR(BrokenBondCompressionTerm::damping_ratio_of_restitution(0.3),
              -std::log(0.3) /
                  std::sqrt(std::numbers::pi * std::numbers::pi + std::log(0.3) * std::log(0.3)),
              1e-15);
  EXPECT_EQ(BrokenBondCompressionTerm::damping_ratio_of_restitution(1.0), 0.0);
}

// The damped stable step is below the undamped one, and a fully broken, compressed block with
// random velocities integrated at 0.95 of it does not gain energy (the dashpots only take).
TEST(BrokenBondCompression, DampedStableStepHolds) {
  Options o = with_compression();
  o.failure = "{type: equivalent_strain, critical_equivalent_strain: 0.0325, "
              "broken_bonds: compression, restitution: 0.3}";
  Block damped_blk(o);
  Block plain_blk(with_compression());
  break_all(*damped_blk.domain);
  break_all(*plain_blk.domain);
  BrokenBondCompressionTerm damped(damped_blk.scene, *damped_blk.domain, 0);
  BrokenBondCompressionTerm plain(plain_blk.scene, *plain_blk.domain, 0);
  const double dt_damped = damped.stable_dt(), dt_plain = plain.stable_dt();
  std::printf("stable dt: undamped %.4g s, restitution 0.3 %.4g s\n", dt_plain, dt_damped);
  ASSERT_LT(dt_damped, dt_plain);
  ASSERT_GT(dt_damped, 0.0);
  const double e = -2e-3, h[9] = {e, 0, 0, 0, e, 0, 0, 0, e};
  std::vector<double> u = damped_blk.affine(h), v(u.size()), f(u.size());
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> uni(-1.0, 1.0);
  for (double& x : v) x = 0.05 * uni(rng);
  const double rho = o.density;
  const auto kinetic = [&] {
    double k = 0.0;
    for (long i = 0; i < damped_blk.n(); ++i)
      for (int a = 0; a < 3; ++a)
        k += 0.5 * rho * damped_blk.domain->volume[i] * v[3 * i + a] * v[3 * i + a];
    return k;
  };
  double start = 0.0, end = 0.0;
  for (int step = 0; step < 3000; ++step) {
    std::fill(f.begin(), f.end(), 0.0);
    ForceInput in;
    in.time = step * 0.95 * dt_damped;
    in.u = u.data();
    in.v = v.data();
    in.force = f.data();
    in.want_energy = true;
    damped.add_forces(in);
    const double total = kinetic() + in.energy;
    if (step == 0) start = total;
    end = total;
    ASSERT_TRUE(std::isfinite(total));
    for (std::size_t k = 0; k < u.size(); ++k) v[k] += 0.95 * dt_damped * f[k] / rho;
    for (std::size_t k = 0; k < u.size(); ++k) u[k] += 0.95 * dt_damped * v[k];
  }
  std::printf("energy %.4g -> %.4g J over 3000 steps at 0.95 of the damped step\n", start, end);
  EXPECT_LT(end, start);
}

// restitution is a physical property in (0, 1], only meaningful for broken_bonds: compression.
TEST(BrokenBondCompression, RestitutionIsValidated) {
  for (const char* failure :
       {"{type: equivalent_strain, critical_equivalent_strain: 0.03, restitution: 0.3}",
        "{type: equivalent_strain, critical_equivalent_strain: 0.03, broken_bonds: compression, "
        "restitution: 0}",
        "{type: equivalent_strain, critical_equivalent_strain: 0.03, broken_bonds: compression, "
        "restitution: 1.5}"}) {
    Options o = with_compression();
    o.failure = failure;
    try {
      parse_scene(scene_text(o), "corr-unit");
      ADD_FAILURE() << "accepted " << failure;
    } catch (const InputError& err) {
      EXPECT_NE(std::string(err.what()).find("restitution"), std::string::npos) << err.what();
    }
  }
}
