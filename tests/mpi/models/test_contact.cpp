// Contact on 1, 2 and 3 ranks: every rank holds the rigid points as ghosts, each ice point's
// contact sum runs over rigid points in scene-id order, so a run on MPI_COMM_WORLD matches
// the same run on one rank (MPI_COMM_SELF) bitwise; the body force matches to round-off.
#include "icepd/models/contact.hpp"
#include "icepd/run/solver.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

using namespace icepd;

namespace {

// PMB block with bond breaking, crushed by a pile: contact, fracture and partition boundaries
// all in play within 400 steps.
const char* kScene = "name: crush\n"
                     "lattice: {spacing: 0.01}\n"
                     "materials:\n"
                     "  ice: {model: pmb, density: 900, youngs_modulus: 120e6,\n"
                     "        failure: {type: critical_stretch, critical_stretch: 0.002}}\n"
                     "bodies:\n"
                     "  - name: ice\n"
                     "    material: ice\n"
                     "    shape: {type: box, min: [0, 0, 0], max: [0.1, 0.08, 0.03]}\n"
                     "  - name: pile\n"
                     "    rigid: true\n"
                     "    shape: {type: cylinder, base: [-0.022, 0.04, -0.01], axis: z,\n"
                     "            radius: 0.025, length: 0.05}\n"
                     "    motion: {velocity: [3, 0, 0]}\n"
                     "boundaries:\n"
                     "  - {name: back, body: ice, type: fixed,\n"
                     "     region: {type: edges, sides: [xmax], layers: 2}}\n"
                     "time: {dt: 2e-6, steps: 400}\n";

const ContactTerm* contact_of(const Solver& s) {
  for (const auto& t : s.terms())
    if (const auto* c = dynamic_cast<const ContactTerm*>(t.get())) return c;
  return nullptr;
}

// The world run against the single-rank run, bitwise per point; the body force and (with
// dashpots) the booked dissipation to round-off.
void expect_world_matches_single_rank(const std::string& text) {
  const Scene scene = parse_scene(text, "crush");
  Solver world(MPI_COMM_WORLD, scene);
  Solver single(MPI_COMM_SELF, scene);
  for (int chunk = 0; chunk < 4; ++chunk) {
    world.advance(100);
    single.advance(100);
    for (const char* field : {"displacement", "velocity", "damage"}) {
      const std::vector<double> a = world.gather_natural(field);
      const std::vector<double> b = single.gather_natural(field);
      ASSERT_EQ(a.size(), b.size());
      long differ = 0;
      for (std::size_t k = 0; k < a.size(); ++k) differ += a[k] != b[k] ? 1 : 0;
      EXPECT_EQ(differ, 0) << field << " after " << 100 * (chunk + 1) << " steps";
    }
    // Force on the pile: same pairs, summed over ranks in another order (round-off only).
    const std::vector<double> fw = world.body_forces(), fs = single.body_forces();
    const double scale = std::hypot(fs[3], fs[4], fs[5]);
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(fw[3 + c], fs[3 + c], 1e-12 * scale + 1e-300);
    const double dw = contact_of(world)->dissipated_energy(),
                 ds = contact_of(single)->dissipated_energy();
    double total_w = 0.0;
    MPI_Allreduce(&dw, &total_w, 1, MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
    EXPECT_NEAR(total_w, ds, 1e-12 * ds + 1e-300);
  }
  // The test crushed something: force on the pile and broken bonds.
  const std::vector<double> f = single.body_forces();
  EXPECT_LT(f[3], 0.0); // the ice pushes the +x-moving pile back
  const std::vector<double> damage = single.gather_natural("damage");
  double total = 0.0;
  for (double d : damage) total += d;
  EXPECT_GT(total, 0.0);
}

} // namespace

TEST(ContactMpi, WorldRunMatchesSingleRankBitwise) {
  expect_world_matches_single_rank(kScene);
}

// With contact dashpots (velocity-dependent forces): still per point in a fixed order.
TEST(ContactMpi, DampedWorldRunMatchesSingleRankBitwise) {
  expect_world_matches_single_rank(std::string(kScene) + "contact: {damping_ratio: 0.5}\n");
}

TEST(ContactMpi, BodyForceIsMinusTheIceContactForcesOverRanks) {
  const Scene scene = parse_scene(kScene, "crush");
  Solver s(MPI_COMM_WORLD, scene);
  s.advance(150);
  const Domain& d = s.domain();
  auto* c = const_cast<ContactTerm*>(contact_of(s));
  ASSERT_NE(c, nullptr);
  // Re-evaluate only the contact term at the current state (u with current ghosts).
  GhostField ug(d, 3);
  const double* u = s.displacement();
  std::copy(u, u + 3 * d.n_owned, ug.data());
  s.restore_state();
  ug.exchange();
  const double* ul = ug.data();
  std::vector<double> force(static_cast<std::size_t>(3 * d.n_owned), 0.0);
  ForceInput in;
  in.time = 150 * s.dt();
  in.u = ul;
  in.force = force.data();
  c->add_forces(in);
  double mine[3] = {0, 0, 0}, total[3] = {0, 0, 0};
  for (long i = 0; i < d.n_owned; ++i)
    if (d.body[i] == 0)
      for (int k = 0; k < 3; ++k) mine[k] += force[3 * i + k] * d.volume[i];
  MPI_Allreduce(mine, total, 3, MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
  std::vector<double> body(6, 0.0), body_total(6, 0.0);
  c->add_body_forces(body);
  MPI_Allreduce(body.data(), body_total.data(), 6, MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
  const double scale = std::hypot(total[0], total[1], total[2]);
  ASSERT_GT(scale, 0.0);
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(body_total[3 + k], -total[k], 1e-13 * scale);
}
