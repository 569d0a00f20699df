"""Bitwise partition invariance of the ice-cylinder scene (inputs/ice-cylinder-quick.yaml,
shrunk with --set as in test_ice_cylinder.py, through first contact and the first broken
bonds): displacement, velocity and damage identical on 1 and 2 ranks; the ice-force history
(a sum over ranks in a different order) equal to round-off."""

import unittest

import numpy as np

import icepd_run
from test_ice_cylinder import run_small


class IcePartitionInvariance(unittest.TestCase):
    def test_fields_bitwise_and_force_to_round_off_on_1_and_2_ranks(self):
        fields, hist = {}, {}
        with icepd_run.tempdir() as tmp:
            for ranks in (1, 2):
                out = "%s/np%d" % (tmp, ranks)
                run_small(out, ranks, ["--set", "time.end_time=0.006"])
                fields[ranks] = icepd_run.last_snapshot(out)
                hist[ranks] = icepd_run.history(out)
        ref = fields[1]
        self.assertGreater(np.count_nonzero(ref["damage"]), 0,
                           "the run must reach fracture to test damage invariance")
        for field in ("displacement", "velocity", "damage", "von_mises_stress"):
            if field not in ref:
                continue
            a, b = ref[field], fields[2][field]
            self.assertEqual(a.shape, b.shape)
            diff = np.flatnonzero((a != b).reshape(a.shape[0], -1).any(axis=1))
            self.assertEqual(diff.size, 0, "%s differs at %d points, first scene id %s" %
                             (field, diff.size, diff[:1].tolist()))
        f1, f2 = hist[1]["force/pile"], hist[2]["force/pile"]
        self.assertEqual(f1.shape, f2.shape)
        scale = np.abs(f1).max()
        self.assertGreater(scale, 0.0, "no contact happened")
        self.assertLessEqual(np.abs(f1 - f2).max(), 1e-12 * scale)
        np.testing.assert_allclose(hist[2]["pile_position/pile"], hist[1]["pile_position/pile"],
                                   rtol=1e-12, atol=1e-15)


if __name__ == "__main__":
    unittest.main()
