"""Ice-cylinder crushing (paper Sec. 5.1-5.2) on a shrunk inputs/ice-cylinder-quick.yaml: a
0.2 m x 0.2 m x 0.03 m plate, the d = 50 mm pile at 1 m/s for 25 mm of travel. Checks:
- the ice force is exactly zero until the pile is within 2 r_sh of the first ice points,
- it then rises to the order of the crushing load E * E_cr * d * h (paper Table 1 is 1-5 kN
  for d h = 0.05 m x 0.06 m), resisting the motion (the faceted lattice pile's flanks aside),
- it shows repeated load-unload cycles (the paper's Figs. 5-10 sawtooth),
- the damage is in front of and around the pile path, not at the fixed edges,
- the pile-work column equals the energy the ice received before anything breaks,
- through the fracture, pile work = kinetic + strain (incl. stabilisation) + contact energy
  + dissipated energy (the ledger closes), and no energy is created."""

import unittest

import numpy as np

import icepd_run

SPEED = 1.0
PLATE = (0.2, 0.2, 0.03)
PILE_X0, PILE_Y, RADIUS = -0.025, 0.1, 0.025
DX, R_SH = 0.01, 0.005
E, E_CR = 120e6, 0.0325
OVERRIDES = [
    "--set", "bodies.0.shape.max=[%g,%g,%g]" % PLATE,
    "--set", "bodies.1.shape.base=[%g,%g,-0.01]" % (PILE_X0, PILE_Y),
    "--set", "bodies.1.shape.length=0.05",
    "--set", "time.end_time=0.025",
    "--set", "output.fields_every=0",
    "--set", "output.history_every=5",
]


def run_small(out_dir, ranks=1, extra=()):
    scene = icepd_run.scene_path("inputs", "ice-cylinder-quick.yaml")
    icepd_run.run(scene, out_dir, ranks=ranks, args=[*OVERRIDES, *extra])


class IceCylinder(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = icepd_run.tempdir()
        out = cls.tmp.name + "/run"
        run_small(out)
        cls.h = icepd_run.history(out)
        cls.fields = icepd_run.last_snapshot(out)

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def resisting_force(self):
        # Force of the ice on the pile along the motion (+x), sign flipped: positive = resisting.
        return -self.h["force/pile"][:, 0]

    def test_force_zero_before_contact_then_rises(self):
        t = self.h["time"]
        f = self.resisting_force()
        # Geometric contact time from the lattices: the first moment any pile point, moving at
        # SPEED along x, comes within 2 r_sh of an ice point (before that the ice is at rest).
        pos = self.fields["position"]
        pile, ice = pos[pos[:, 0] < 0], pos[pos[:, 0] >= 0]
        ice = ice[ice[:, 0] < ice[:, 0].min() + 1e-9]  # the free-edge layer
        lateral = np.hypot(ice[None, :, 1] - pile[:, None, 1], ice[None, :, 2] - pile[:, None, 2])
        gap = ice[None, :, 0] - pile[:, None, 0] - np.sqrt(
            np.maximum((2 * R_SH) ** 2 - lateral ** 2, 0.0))
        t_contact = gap[lateral < 2 * R_SH].min() / SPEED
        before = t < t_contact - 1e-6
        self.assertGreater(np.count_nonzero(before), 20)
        self.assertTrue(np.all(self.h["force/pile"][before] == 0.0),
                        "ice force before contact: max %g N" % np.abs(f[before]).max())
        self.assertTrue(np.all(self.h["kinetic_energy"][before] == 0.0))
        # The force starts within a couple of samples (5 steps each) of geometric contact.
        first = t[np.argmax(f > 0)]
        self.assertGreaterEqual(first, t_contact - 1e-6)
        self.assertLess(first - t_contact, 2 * (t[1] - t[0]))
        # Order of magnitude: crushing stress ~ E E_cr over the contact area d x h.
        scale = E * E_CR * 2 * RADIUS * PLATE[2]
        self.assertGreater(f.max(), 0.05 * scale)
        self.assertLess(f.max(), 2.0 * scale)
        # Contact pairs only push, but the lattice pile is faceted: once the ice in front is
        # crushed away, an ice point beside the pile and a little behind the pile point it
        # touches pushes the pile forward (seen at step 4360: the only 4 pairs, pile points at
        # (0.01, +-0.02) m from the axis, ice points 0.2 mm behind them). Those flank pushes are
        # small; a pulling contact law or a sign error would give forces of the peak's order.
        self.assertGreater(f.min(), -0.02 * f.max())
        # Symmetric scene (pile on the plate's mid-line): the sideways force stays small.
        self.assertLess(np.abs(self.h["force/pile"][:, 1]).max(), 0.1 * f.max())

    def test_repeated_load_unload_cycles(self):
        f = self.resisting_force()
        peak = f.max()
        # A cycle: the force climbs above 30 % of the peak after having dropped below 5 %.
        cycles, armed = 0, True
        for v in f:
            if armed and v > 0.3 * peak:
                cycles += 1
                armed = False
            elif v < 0.05 * peak:
                armed = True
        self.assertGreaterEqual(cycles, 2, "load cycles seen: %d" % cycles)
        # The pile kept crushing: damage grows between the cycles.
        dmg = self.h["damaged_fraction"]
        self.assertGreater(dmg[-1], 2 * dmg[np.argmax(dmg > 0)])

    def test_damage_in_front_of_the_pile(self):
        pos, dmg = self.fields["position"], self.fields["damage"]
        ice = pos[:, 0] >= 0  # reference positions: the pile's are all at x < 0
        w = dmg[ice]
        self.assertGreater(w.sum(), 0)
        c = (pos[ice] * w[:, None]).sum(axis=0) / w.sum()
        pile_front = self.h["pile_position/pile"][-1, 0] + RADIUS
        delta = 3 * DX
        # Centroid on the pile path (mid-line) and between the free edge and the pile front.
        self.assertLess(abs(c[1] - PILE_Y), RADIUS)
        self.assertGreater(c[0], 0.0)
        self.assertLess(c[0], pile_front + delta)
        # Most damage lies in the band the pile sweeps (radius + horizon), not at fixed edges.
        band = np.abs(pos[ice][:, 1] - PILE_Y) < RADIUS + delta
        self.assertGreater(w[band].sum(), 0.8 * w.sum())
        edges = (pos[ice][:, 0] > PLATE[0] - 3 * DX) | (pos[ice][:, 1] < 3 * DX) | \
                (pos[ice][:, 1] > PLATE[1] - 3 * DX)
        self.assertLess(w[edges].sum(), 0.05 * w.sum())

    def test_pile_work_matches_energy_before_fracture(self):
        # Until the first bond breaks, everything the pile does goes into the ice: kinetic +
        # strain + contact energy (paper Eq. 17's potential). Checks force and potential agree.
        # The strain energy includes the stabilisation springs' energy.
        h = self.h
        intact = h["damaged_fraction"] == 0
        work = h["rigid_body_work"][intact]
        stored = (h["kinetic_energy"] + h["strain_energy"] + h["contact_energy"])[intact]
        loaded = work > 0.05 * work.max()
        self.assertGreater(np.count_nonzero(loaded), 10)
        rel = np.abs(stored[loaded] - work[loaded]) / work[loaded]
        self.assertLess(rel.max(), 0.03, "energy balance error %.3g" % rel.max())

    def test_energy_balance_through_fracture(self):
        # Conservation with bond breaking: the pile's work = kinetic + strain + contact energy
        # + the energy the broken bonds released (dissipated_energy column), at every sample
        # once the pile has done 5 % of its final work. (Before the correspondence model booked
        # exactly the energy its points lose at a break, this was off by 3x.)
        h = self.h
        work = h["rigid_body_work"]
        held = h["kinetic_energy"] + h["strain_energy"] + h["contact_energy"]
        self.assertGreater(h["damaged_fraction"][-1], 0.01)
        loaded = work > 0.05 * work.max()
        self.assertGreater(np.count_nonzero(loaded), 100)
        rel = np.abs(held + h["dissipated_energy"] - work)[loaded] / work[loaded]
        worst = np.argmax(rel)
        self.assertLess(rel[worst], 0.05, "energy balance error %.3g at t = %.4g s" %
                        (rel[worst], h["time"][loaded][worst]))

    def test_no_energy_created(self):
        # The pile is the only energy source; bond breaking only dissipates. So at every sample
        # kinetic + contact energy (+ strain energy >= 0) stays below the work the pile has done.
        # (Before the fix, points refitted to a nearly flat remainder of their family after a
        # break gained energy: 26 J of kinetic energy from 16 J of work here.)
        h = self.h
        held = h["kinetic_energy"] + h["contact_energy"]
        work = h["rigid_body_work"]
        self.assertGreater(work[-1], 0.0)
        excess = held - work
        worst = np.argmax(excess)
        self.assertLess(excess[worst], 0.02 * work.max(),
                        "energy created: %.4g J held vs %.4g J of work at t = %.4g s" %
                        (held[worst], work[worst], h["time"][worst]))


if __name__ == "__main__":
    unittest.main()
