"""The history column unsupported_points (correspondence only): a one-layer plate, whose every
shape tensor is singular, counts all its points on every row on 1 and 2 ranks; a block that
breaks bonds starts at 0 and never loses the count it gained (bonds do not heal); a PMB run has
no such column."""

import os
import unittest

import numpy as np

import icepd_run as ir

BLOCK = os.path.join(ir.SOURCE_DIR, "tests", "stability", "scenes", "block.yaml")
PLATE = ["--set", "bodies.0.shape.max=[0.08,0.08,0.01]", "--set",
         "boundaries.0.region.sides=[xmin]", "--set", "materials.ice.model=correspondence",
         "--set", "materials.ice.poisson_ratio=0.3", "--set", "time.steps=20"]


class UnsupportedHistory(unittest.TestCase):
    def test_one_layer_plate_counts_every_point(self):
        for ranks in (1, 2):
            with self.subTest(ranks=ranks), ir.tempdir() as d:
                ir.run(BLOCK, d, ranks=ranks, args=PLATE + ["--set", "time.dt=1e-6"])
                h = ir.history(d)
                points = len(ir.last_snapshot(d)["position"])
                self.assertGreater(points, 0)
                np.testing.assert_array_equal(h["unsupported_points"],
                                              np.full(len(h["step"]), points))

    def test_breaking_block_count_grows_from_zero(self):
        scene = ir.scene_path("tests", "scenes", "verification", "correspondence-break.yaml")
        with ir.tempdir() as d:
            ir.run(scene, d, ranks=2, args=["--set", "time.steps=150"])
            u = ir.history(d)["unsupported_points"]
            self.assertEqual(u[0], 0)
            self.assertGreater(u[-1], 0)
            self.assertTrue(np.all(np.diff(u) >= 0), u)

    def test_pmb_has_no_column(self):
        with ir.tempdir() as d:
            ir.run(BLOCK, d, args=["--set", "time.steps=5"])
            self.assertNotIn("unsupported_points", ir.history(d))


if __name__ == "__main__":
    unittest.main()
