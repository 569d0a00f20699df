"""Error against run time (tools/icepd-convergence) on the analytic oscillator
(tests/stability/scenes/oscillator.yaml: one free PMB point bonded to a fixed one, exact
u = (v0/omega) sin(omega t)). Ladder: time.safety_factor 0.1 ... 0.0125 for both integrators.

Expected orders in dt: velocity at t_end, symplectic Euler 1 and velocity Verlet 2 (measured
1.05 and 2.14); displacement, 2 for both (u0 = 0 makes a(u0) = 0, so symplectic Euler's
positions equal the staggered leapfrog's; measured 2.00, 1.99). Tolerance +-0.3 on each order,
and the error must fall monotonically along the ladder."""

import csv
import json
import os
import subprocess
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "support"))
import icepd_run as ir  # noqa: E402

TOOL = os.path.join(ir.SOURCE_DIR, "tools", "icepd-convergence")
SCENE = ir.scene_path("tests", "stability", "scenes", "oscillator.yaml")


def ladder(out, metric):
    p = subprocess.run(["/usr/bin/python3", TOOL, SCENE, "--out", out, "--icepd", ir.BIN,
                        "--safety-factors", "0.1,0.05,0.025,0.0125",
                        "--integrators", "symplectic_euler,velocity_verlet",
                        "--reference", "analytic:oscillator", "--metric", metric],
                       capture_output=True, text=True, env=ir.MPI_ENV, timeout=600)
    if p.returncode != 0:
        raise AssertionError(p.stdout + p.stderr)
    print(p.stdout)
    with open(os.path.join(out, "convergence.json")) as f:
        return json.load(f)


class Convergence(unittest.TestCase):
    def check(self, metric, expected):
        with tempfile.TemporaryDirectory(prefix="icepd-conv-") as d:
            res = ladder(d, metric)
            self.assertTrue(os.path.getsize(os.path.join(d, "work_precision.png")) > 1000)
            with open(os.path.join(d, "convergence.csv")) as f:
                rows = list(csv.DictReader(f))
        self.assertEqual(len(rows), 8)
        self.assertEqual(res["ladder"], "dt")
        for integ, order in expected.items():
            errs = [r["error"] for r in sorted(
                (r for r in res["rows"] if r["integrator"] == integ), key=lambda r: -r["dt"])]
            self.assertTrue(all(b < a for a, b in zip(errs, errs[1:])), (integ, errs))
            self.assertLess(abs(res["orders"][integ] - order), 0.3, (integ, res["orders"]))

    def test_velocity_orders_1_and_2(self):
        self.check("final_velocity", {"symplectic_euler": 1.0, "velocity_verlet": 2.0})

    def test_displacement_order_2(self):
        self.check("final_displacement", {"symplectic_euler": 2.0, "velocity_verlet": 2.0})


if __name__ == "__main__":
    unittest.main()
