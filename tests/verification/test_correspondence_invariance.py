"""Bitwise partition invariance of a correspondence scene with bond breaking: displacement,
velocity, damage and von Mises stress after 300 steps are identical on 1, 2 and 3 ranks. The
model exchanges the Green strain (failure test, Eq. 9) and A = P K^-1 plus the stabilisation
data between its passes, and refreshes K^-1 of points that lost bonds; all of it must give
the same bits on every partition."""

import unittest

import numpy as np

import icepd_run


class CorrespondencePartitionInvariance(unittest.TestCase):
    def test_correspondence_breaking_bitwise_on_1_2_3_ranks(self):
        scene = icepd_run.scene_path("tests", "scenes", "verification", "correspondence-break.yaml")
        results = {}
        with icepd_run.tempdir() as tmp:
            for ranks in (1, 2, 3):
                out = "%s/np%d" % (tmp, ranks)
                icepd_run.run(scene, out, ranks=ranks)
                results[ranks] = icepd_run.last_snapshot(out)
        ref = results[1]
        self.assertEqual(ref["step"], 300)
        broken = np.count_nonzero(ref["damage"])
        self.assertGreater(broken, 0, "the scene must break bonds to test damage invariance")
        self.assertLess(broken, ref["damage"].size, "not everything should be broken")
        self.assertGreater(np.abs(ref["displacement"]).max(), 0.0)
        for ranks in (2, 3):
            for field in ("displacement", "velocity", "damage", "von_mises_stress"):
                a, b = ref[field], results[ranks][field]
                self.assertEqual(a.shape, b.shape)
                self.assertTrue(np.array_equal(a, b),
                                "%s differs on %d ranks at %d points" %
                                (field, ranks,
                                 np.count_nonzero((a != b).reshape(a.shape[0], -1).any(axis=1))))


if __name__ == "__main__":
    unittest.main()
