"""Energy conservation through fracture for the correspondence model (docs/models.md,
"Removing broken bonds"): tests/scenes/verification/correspondence-break.yaml, an ice block
clamped at x = 0 and thrown at ~6 m/s, 300 steps, 35 % of its bonds broken. Energy
conservation E(t) + D(t) = E(0) + W(t) (kinetic + strain incl. stabilisation; D the energy the
broken bonds released; W the work of the clamp) is the independent check. The same run without
failure sets the time integrator's own error (symplectic Euler at 0.8 x the stable step, the
clamp's shock in the first steps): fracture may not add to it. Before removing a bond only
dissipated, this balance was off by 1.89 E(0) on this scene."""

import unittest

import numpy as np

import icepd_run


def balance_error(out_dir):
    h = icepd_run.history(out_dir)
    energy = h["kinetic_energy"] + h["strain_energy"]
    error = np.abs(energy + h["dissipated_energy"] - energy[0] - h["external_work"]) / energy[0]
    return h, error


class CorrespondenceEnergyThroughFracture(unittest.TestCase):
    SCENE = "correspondence-break.yaml"
    MIN_DAMAGE = 0.2  # damaged fraction at the end: real fracture, not a few bonds
    SETS = ()  # extra --set overrides of every run

    @classmethod
    def setUpClass(cls):
        cls.tmp = icepd_run.tempdir()
        scene = icepd_run.scene_path("tests", "scenes", "verification", cls.SCENE)
        every = ["--set", "output.history_every=1", "--set", "output.fields_every=0"]
        every += [a for s in cls.SETS for a in ("--set", s)]
        cls.broken, cls.intact = cls.tmp.name + "/broken", cls.tmp.name + "/intact"
        icepd_run.run(scene, cls.broken, args=every)
        icepd_run.run(scene, cls.intact,
                      args=[*every, "--set", "materials.ice.failure={type: none}"])

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def test_fracture_adds_no_energy_error(self):
        h, with_failure = balance_error(self.broken)
        h_intact, without = balance_error(self.intact)
        self.assertGreater(h["damaged_fraction"][-1], self.MIN_DAMAGE)
        self.assertTrue(np.all(h_intact["damaged_fraction"] == 0))
        self.assertGreater(np.max(h["dissipated_energy"]), 0.1 * h["kinetic_energy"][0])
        self.assertLess(without.max(), 0.1)  # the integrator's own error on this scene
        self.assertLess(with_failure.max(), without.max() + 0.02,
                        "balance error %.3g with failure, %.3g without" %
                        (with_failure.max(), without.max()))

    def test_restart_mid_fracture_is_bitwise(self):
        # Retention and the broken bonds' K^-1 must survive a checkpoint: stop at step 150 (bonds
        # breaking), continue to 300 on 3 ranks, compare with the uninterrupted 1-rank run.
        scene = icepd_run.scene_path("tests", "scenes", "verification", self.SCENE)
        out = self.tmp.name + "/restarted"
        common = [a for s in self.SETS for a in ("--set", s)] + ["--set", "output.fields_every=0", "--set",
                  "checkpoint={every_steps: 150, keep: 1}"]
        icepd_run.run(scene, out, ranks=2, args=[*common, "--set", "time.steps=150"])
        first = icepd_run.history(out)
        self.assertGreater(first["damaged_fraction"][-1], 0.05)
        icepd_run.run(scene, out, ranks=3,
                      args=[*common, "--set", "time.steps=300", "--restart", "latest"])
        got, ref = icepd_run.last_snapshot(out), icepd_run.last_snapshot(self.broken)
        self.assertEqual(got["step"], 300)
        for field in ("displacement", "velocity", "damage"):
            self.assertTrue(np.array_equal(got[field], ref[field]), field)

    def test_dissipation_never_decreases(self):
        h, _ = balance_error(self.broken)
        self.assertTrue(np.all(np.diff(h["dissipated_energy"]) >= 0.0))


class BondLevelEnergyThroughFracture(CorrespondenceEnergyThroughFracture):
    """The same checks on the bond-level formulation (no stabilisation): its stored energy is
    the bond average of W(F_b), and a break removes the bond's share and refits K^-1."""
    SCENE = "bond-level-break.yaml"
    MIN_DAMAGE = 0.1  # measured 0.129: no zero-energy motion inflates the damage here


class BondLevelDampedEnergyThroughFracture(BondLevelEnergyThroughFracture):
    """The same with a dashpot on the compressed broken bonds (failure.restitution = 0.3): its
    work, integrated over the evaluation times, is booked as dissipation and must close the
    balance as well, and must survive a restart on another rank count (its power sample)."""
    SETS = ("materials.ice.failure.restitution=0.3",)

    def test_dashpots_dissipate(self):
        # Some broken bonds here close while they move, so the dashpots take energy out (this
        # block breaks mostly in tension: measured 3.0e-4 of E(0)), never give it back, and are
        # part of the dissipation the balance above closed with. No column without dashpots.
        h = icepd_run.history(self.broken)
        energy0 = h["kinetic_energy"][0] + h["strain_energy"][0]
        dashpot = h["broken_bond_dashpot_dissipation"]
        self.assertGreater(dashpot[-1], 1e-4 * energy0)
        self.assertGreaterEqual(np.diff(dashpot).min(), 0.0)
        self.assertLess(dashpot[-1], h["dissipated_energy"][-1] + 1e-12 * energy0)
        self.assertNotIn("broken_bond_dashpot_dissipation", icepd_run.history(self.intact))


if __name__ == "__main__":
    unittest.main()
