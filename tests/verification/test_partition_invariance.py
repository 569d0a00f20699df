"""Bitwise partition invariance: every per-point field of a run with bond breaking is identical
on 1, 2, 3 and 4 ranks (the METIS partitions differ; 4 ranks run oversubscribed on a 2-core box).

- PMB (one ghost exchange: u);
- LPS (adds the dilatation exchange between its two passes; bonds broken in the dilatation
  pass must break at both ends on every partition);
- correspondence (exchanges the Green strain for the Eq. 9 failure test and A = P K^-1 plus the
  stabilisation data, and refreshes K^-1 of points that lost bonds);
- bond-level correspondence (exchanges H for the bond-level failure test, then A, H and
  retention / m for the force pass; broken bonds in compression);
- the correspondence block and a PMB block pushed by a rigid pile on a jittered lattice
  (lattice.jitter: every bond its own length, so per-bond lengths and weights instead of the
  lattice's classes, families of every size, edge layers counted from the lattice sites, the
  jittered pile's contact), on 1, 2 and 3 ranks, the reference positions included."""

import unittest

import numpy as np

import icepd_run

RANKS = (1, 2, 3, 4)


class PartitionInvariance(unittest.TestCase):
    def check_bitwise(self, scene_file, steps, fields, sets=(), ranks_list=RANKS):
        scene = icepd_run.scene_path("tests", "scenes", "verification", scene_file)
        args = [a for s in sets for a in ("--set", s)]
        results = {}
        with icepd_run.tempdir() as tmp:
            for ranks in ranks_list:
                out = "%s/np%d" % (tmp, ranks)
                icepd_run.run(scene, out, ranks=ranks, args=args)
                results[ranks] = icepd_run.last_snapshot(out)
        ref = results[1]
        self.assertEqual(ref["step"], steps)
        broken = np.count_nonzero(ref["damage"])
        self.assertGreater(broken, 0, "the scene must break bonds to test damage invariance")
        self.assertLess(broken, ref["damage"].size, "not everything should be broken")
        self.assertGreater(np.abs(ref["displacement"]).max(), 0.0)
        for ranks in ranks_list[1:]:
            for field in fields:
                a, b = ref[field], results[ranks][field]
                self.assertEqual(a.shape, b.shape)
                differ = np.flatnonzero((a != b).reshape(a.shape[0], -1).any(axis=1))
                self.assertEqual(differ.size, 0, "%s differs on %d ranks at %d points, first "
                                 "scene id %s" % (field, ranks, differ.size, differ[:1].tolist()))

    def test_pmb_breaking(self):
        self.check_bitwise("pmb-breaking.yaml", 300, ("displacement", "velocity", "damage"))

    def test_lps_breaking(self):
        self.check_bitwise("lps-invariance.yaml", 80, ("displacement", "velocity", "damage"))

    def test_correspondence_breaking(self):
        self.check_bitwise("correspondence-break.yaml", 300,
                           ("displacement", "velocity", "damage", "von_mises_stress"))

    def test_bond_level_breaking(self):
        self.check_bitwise("bond-level-break.yaml", 300,
                           ("displacement", "velocity", "damage", "von_mises_stress"))

    def test_bond_level_breaking_damped(self):
        # Dashpots on the compressed broken bonds read the neighbours' velocities (an exchange).
        self.check_bitwise("bond-level-break.yaml", 300,
                           ("displacement", "velocity", "damage", "von_mises_stress"),
                           sets=("materials.ice.failure.restitution=0.3",), ranks_list=(1, 2, 3))

    def test_correspondence_breaking_jittered(self):
        self.check_bitwise("correspondence-break.yaml", 300,
                           ("position", "displacement", "velocity", "damage",
                            "von_mises_stress"),
                           sets=("lattice.jitter=0.45", "lattice.seed=11"), ranks_list=(1, 2, 3))

    def test_pmb_pushed_by_jittered_pile(self):
        self.check_bitwise("pmb-jittered-pile.yaml", 200,
                           ("position", "displacement", "velocity", "damage"),
                           ranks_list=(1, 2, 3))


if __name__ == "__main__":
    unittest.main()
