"""Error against run time (tools/icepd-convergence).

Time ladder, on the analytic oscillator (tests/stability/scenes/oscillator.yaml: one free PMB
point bonded to a fixed one, exact u = (v0/omega) sin(omega t)): time.safety_factor 0.1 ...
0.0125 for both integrators. Expected orders in dt: velocity at t_end, symplectic Euler 1 and
velocity Verlet 2 (measured 1.05 and 2.14); displacement, 2 for both (u0 = 0 makes a(u0) = 0,
so symplectic Euler's positions equal the staggered leapfrog's; measured 2.00, 1.99).
Tolerance +-0.3 on each order, and the error must fall monotonically along the ladder.

Spatial ladder, on the fixed-free PMB bar (tests/scenes/verification/pmb-bar.yaml): the
fundamental frequency against 1-D bar theory, f = sqrt(E/rho)/(4L) (with the Rayleigh-Love
factor), at dx = 10, 5, 2.5 mm with delta = 3 dx (delta-convergence at fixed m). At m = 3 the
lattice's own bar modulus is within 0.3 % of E, so the leading error is the free surfaces'
missing bonds: a layer about delta thick on the bar's sides is softer, the stiffness deficit is
proportional to delta / w, hence order 1 in dx (dispersion, O((k delta)^2) ~ 1e-3, and the time
step, O(dt^2), are far smaller). Measured order 1.02 (pairwise 0.99, 1.04); tolerance +-0.25,
errors must fall monotonically, and the PD bar must be softer than the continuum (f < f_bar).
The two coarser lattices with --reference finest and two metrics check the multi-metric path
used for the ice scene (errors recomputed here), and --reuse (nothing rerun, same numbers)."""

import math

import csv
import json
import os
import tempfile
import unittest

import icepd_run as ir

TOOL = os.path.join(ir.SOURCE_DIR, "tools", "icepd-convergence")
SCENE = ir.scene_path("tests", "stability", "scenes", "oscillator.yaml")
BAR = ir.scene_path("tests", "scenes", "verification", "pmb-bar.yaml")
BAR_SPACINGS = "0.01,0.005,0.0025"


def tool(scene, out, *args):
    p = ir.tool(TOOL, scene, "--out", out, "--icepd", ir.BIN, *args, timeout=600)
    if p.returncode != 0:
        raise AssertionError(p.stdout + p.stderr)
    print(p.stdout)
    with open(os.path.join(out, "convergence.json")) as f:
        return json.load(f)


def ladder(out, metric):
    return tool(SCENE, out, "--safety-factors", "0.1,0.05,0.025,0.0125",
                "--integrators", "symplectic_euler,velocity_verlet",
                "--reference", "analytic:oscillator", "--metric", metric)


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


class SpatialConvergence(unittest.TestCase):
    def test_bar_frequency_first_order_in_dx(self):
        with tempfile.TemporaryDirectory(prefix="icepd-conv-bar-") as d:
            res = tool(BAR, os.path.join(d, "analytic"), "--spacings", BAR_SPACINGS,
                       "--horizon-factors", "3", "--integrators", "symplectic_euler",
                       "--reference", "analytic:bar", "--fields-interval", "2.5e-5")
            # Two levels, a snapshot every step (the scene's fields_every: 1).
            fin = tool(BAR, os.path.join(d, "finest"), "--spacings", "0.01,0.005",
                       "--horizon-factors", "3", "--integrators", "symplectic_euler",
                       "--reference", "finest", "--metric",
                       "bar_frequency,kinetic_energy_final", "--set", "output.history_every=1")
            self.assertTrue(os.path.getsize(os.path.join(d, "analytic", "work_precision.png"))
                            > 1000)
            # --reuse: the same ladder again runs nothing and measures the same frequencies.
            stamps = {r["run_dir"]: os.path.getmtime(os.path.join(r["run_dir"], "run.json"))
                      for r in fin["rows"]}
            again = tool(BAR, os.path.join(d, "finest"), "--spacings", "0.01,0.005",
                         "--horizon-factors", "3", "--integrators", "symplectic_euler",
                         "--reference", "finest", "--metric", "bar_frequency", "--reuse")
            for r, b in zip(again["rows"], fin["rows"]):
                self.assertEqual(os.path.getmtime(os.path.join(r["run_dir"], "run.json")),
                                 stamps[r["run_dir"]])
                self.assertEqual(r["metric"], b["metric:bar_frequency"])
        self.assertEqual(res["ladder"], "dx")
        rows = sorted(res["rows"], key=lambda r: -r["spacing"])
        self.assertEqual([r["spacing"] for r in rows], [0.01, 0.005, 0.0025])
        # 1-D bar theory computed here, independently of the tool: L = 0.2 m, w = 0.04 m.
        E, rho, nu, L, w = 120e6, 900.0, 0.25, 0.2, 0.04
        k = math.pi / (2 * L)
        f_bar = math.sqrt(E / rho) / (4 * L) * (1 - 0.5 * nu ** 2 * k ** 2 * w ** 2 / 6)
        for r in rows:
            self.assertAlmostEqual(r["reference_continuum"] / f_bar, 1.0, places=12)
            self.assertLess(r["metric"], f_bar, r)  # missing surface bonds: softer bar
            self.assertAlmostEqual(r["error"], (f_bar - r["metric"]) / f_bar, places=12)
        errs = [r["error"] for r in rows]
        self.assertTrue(all(b < a for a, b in zip(errs, errs[1:])), errs)
        self.assertLess(abs(res["orders"]["symplectic_euler"] - 1.0), 0.25, res["orders"])

        # Multi-metric --reference finest: same lattices and dt, so the same frequencies up to
        # the zero crossing's interpolation (snapshots every step here, every 2nd step at 5 mm
        # above: < 1e-4); errors against the finest run recomputed here.
        frows = sorted(fin["rows"], key=lambda r: -r["spacing"])
        f_fine = frows[-1]["metric:bar_frequency"]
        for r, a in zip(frows, rows):
            self.assertLess(abs(r["metric:bar_frequency"] / a["metric"] - 1.0), 1e-4)
        for r in frows[:-1]:
            self.assertAlmostEqual(r["error:bar_frequency"],
                                   abs(r["metric:bar_frequency"] - f_fine) / f_fine, places=12)
            self.assertGreater(r["error:kinetic_energy_final"], 0.0)
        self.assertIsNone(frows[-1]["error:bar_frequency"])
        self.assertEqual(set(fin["orders_by_metric"]),
                         {"bar_frequency", "kinetic_energy_final"})


if __name__ == "__main__":
    unittest.main()
