"""Bitwise partition invariance of a PMB scene with bond breaking: displacement, velocity and
damage after 300 steps are identical on 1, 2 and 3 ranks (the METIS partitions differ)."""

import unittest

import numpy as np

import icepd_run


class PartitionInvariance(unittest.TestCase):
    def test_pmb_breaking_bitwise_on_1_2_3_ranks(self):
        scene = icepd_run.scene_path("tests", "scenes", "verification", "pmb-breaking.yaml")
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
        for ranks in (2, 3):
            for field in ("displacement", "velocity", "damage"):
                a, b = ref[field], results[ranks][field]
                self.assertEqual(a.shape, b.shape)
                diff = np.flatnonzero((a != b).reshape(a.shape[0], -1).any(axis=1))
                self.assertEqual(diff.size, 0, "%s differs on %d ranks at %d points, first "
                                 "scene id %s" % (field, ranks, diff.size,
                                                  diff[:1].tolist()))


if __name__ == "__main__":
    unittest.main()
