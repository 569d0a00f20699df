"""Stable time step and run-time guard, through the CLI.

- The PMB limit equals Eq. 16 (Silling & Askari 2005) summed here independently over the
  122-point lattice family (paper parameters: rho 900, E 120 MPa, nu 0.3, dx 0.01, delta 3 dx).
- An explicit dt 1.05 x the limit is refused without opt-in (from time.dt and from -ts_dt).
- 0.9 x the limit of a stiff case (E = 200 GPa) runs with a bounded energy error.
- 2.2 x the limit with opt-in is stopped by the guard (Eq. 16 is conservative: on this block the
  run still looks bounded at 2.0 x for 1000 steps; 2.2 x diverges within ~15 steps).
- Each guard fires on an injected NaN / runaway / too long a step (test hooks
  -icepd_inject_nan, -icepd_inject_runaway), names the point, keeps the last good state as a
  diagnostic snapshot, and the history written so far survives; the same on 2 ranks.
"""

import itertools
import json
import math
import os
import re
import unittest

import icepd_run as ir

import h5py

SCENE = ir.scene_path("tests", "stability", "scenes", "block.yaml")
# 8 x 8 x 8 points with the paper's ice: interior points have the full 122-neighbour family.
PAPER = ["bodies.0.shape.max=[0.08,0.08,0.08]", "materials.ice.poisson_ratio=0.3"]
BOUND = 0.25  # energy-balance bound of a bounded run, tools/icepd-stability-matrix


def eq16(rho=900.0, E=120e6, nu=0.3, dx=0.01, m=3):
    """sqrt(2 rho / sum_j V_j c / |xi_j|) over the lattice family |xi| <= m dx of a bulk point."""
    k = E / (3 * (1 - 2 * nu))
    delta = m * dx
    c = 18 * k / (math.pi * delta ** 4)
    total, count = 0.0, 0
    for i, j, l in itertools.product(range(-m, m + 1), repeat=3):
        r = math.sqrt(i * i + j * j + l * l)
        if 0 < r <= m:
            total += dx ** 3 * c / (r * dx)
            count += 1
    return math.sqrt(2 * rho / total), count


def run(out, sets=(), extra=(), ranks=1):
    args = []
    for s in sets:
        args += ["--set", s]
    return ir.run(SCENE, out, ranks=ranks, args=args + list(extra), check=False, timeout=300)


class StableDt(unittest.TestCase):
    def test_eq16_matches_independent_lattice_sum(self):
        expected, count = eq16()
        self.assertEqual(count, 122)
        with ir.tempdir() as d:
            p = run(d, PAPER + ["time.steps=1"])
            self.assertEqual(p.returncode, 0, p.stderr)
            with open(os.path.join(d, "run.json")) as f:
                j = json.load(f)
        print("Eq. 16 PMB limit: icepd %.6e s, independent sum %.6e s" %
              (j["dt_limits"]["pmb:ice"], expected))
        self.assertAlmostEqual(j["dt_limits"]["pmb:ice"] / expected, 1.0, places=9)
        self.assertEqual(j["dt_governing_term"], "pmb:ice")
        self.assertAlmostEqual(j["dt"] / (0.8 * expected), 1.0, places=9)
        self.assertIn("energy_balance_error", j)

    def test_check_prints_each_limit_governing_term_and_dt(self):
        expected, _ = eq16()
        p = ir.icepd(["check", SCENE] + sum((["--set", s] for s in PAPER), []), timeout=120)
        self.assertEqual(p.returncode, 0, p.stderr)
        limit = re.search(r"dt limits\s+pmb:ice = ([0-9.e+-]+) s", p.stdout)
        self.assertIsNotNone(limit, p.stdout)
        self.assertLess(abs(float(limit.group(1)) / expected - 1.0), 5e-4)  # 4 digits printed
        chosen = re.search(r"^dt\s+([0-9.e+-]+) s \(auto, governing term pmb:ice\)", p.stdout,
                           re.M)
        self.assertIsNotNone(chosen, p.stdout)
        self.assertLess(abs(float(chosen.group(1)) / (0.8 * expected) - 1.0), 5e-4)

    def test_refuses_1_05x_limit_without_opt_in(self):
        expected, _ = eq16()
        with ir.tempdir() as d:
            p = run(d, PAPER + ["time.dt=%.10g" % (1.05 * expected)])
        self.assertEqual(p.returncode, 2, p.stderr)
        self.assertIn("pmb:ice", p.stderr)
        self.assertIn("%.4g" % expected, p.stderr)
        self.assertIn("allow_unstable_dt", p.stderr)
        self.assertEqual(len([l for l in p.stderr.splitlines() if "error" in l]), 1, p.stderr)

    def test_refuses_ts_dt_above_limit_without_opt_in(self):
        expected, _ = eq16()
        with ir.tempdir() as d:
            p = run(d, PAPER, extra=["-ts_dt", "%.10g" % (1.05 * expected)])
        self.assertEqual(p.returncode, 2, p.stderr)
        self.assertIn("-ts_dt", p.stderr)
        self.assertIn("pmb:ice", p.stderr)

    def test_stiff_case_at_0_9x_limit_is_bounded(self):
        # E = 200 GPa: limit = Eq. 16 scaled by sqrt(120e6 / 200e9).
        expected = eq16(E=200e9)[0]
        with ir.tempdir() as d:
            p = run(d, PAPER + ["materials.ice.youngs_modulus=200e9",
                                "time.dt=%.10g" % (0.9 * expected), "time.steps=400"])
            self.assertEqual(p.returncode, 0, p.stderr)
            with open(os.path.join(d, "run.json")) as f:
                j = json.load(f)
            h = ir.history(d)
        self.assertAlmostEqual(j["dt_limits"]["pmb:ice"] / expected, 1.0, places=9)
        self.assertLess(j["energy_balance_error"], BOUND)
        self.assertTrue(all(math.isfinite(x) for x in h["kinetic_energy"]))
        self.assertGreater(max(h["strain_energy"]), 0.0)

    def test_2_2x_limit_with_opt_in_is_stopped_by_guard(self):
        expected, _ = eq16()
        with ir.tempdir() as d:
            p = run(d, PAPER + ["time.dt=%.10g" % (2.2 * expected), "time.allow_unstable_dt=true",
                                "time.steps=400"])
            self.assertEqual(p.returncode, 3, p.stderr)
            self.assertIn("warning", p.stderr)
            msg = [l for l in p.stderr.splitlines() if l.startswith("icepd: error")]
            self.assertEqual(len(msg), 1, p.stderr)
            self.assertRegex(msg[0], r"at step \d+ \(t = [0-9.e+-]+ s\)")
            self.assertRegex(msg[0], r"at point \d+ \(body 'block', reference position \(")
            self.assertIn("exceeds the stable limit of 'pmb:ice'", msg[0])
            self.assertIn("largest: pmb:ice", msg[0])
            with open(os.path.join(d, "guard.json")) as f:
                g = json.load(f)
            self.assertLess(g["step"], 400)


class GuardHooks(unittest.TestCase):
    """The test hooks corrupt the state at a step; each guard must fire and name the point."""

    def injected(self, d, extra, ranks=1, point=100):
        p = run(d, ["output.history_every=1", "output.fields_every=10", "time.steps=100"],
                extra=list(extra) + ["-icepd_inject_point", str(point)], ranks=ranks)
        self.assertEqual(p.returncode, 3, p.stdout + p.stderr)
        msg = [l for l in p.stderr.splitlines() if l.startswith("icepd: error")]
        self.assertEqual(len(msg), 1, p.stderr)
        with open(os.path.join(d, "guard.json")) as f:
            return msg[0], json.load(f)

    def position_of(self, d, point):
        with h5py.File(os.path.join(d, "fields.h5"), "r") as f:
            return f["position"][point]

    def test_nan_names_point_keeps_last_good_state_and_history(self):
        with ir.tempdir() as d:
            msg, g = self.injected(d, ["-icepd_inject_nan", "25"])
            self.assertIn("stopped the run at step 25", msg)
            self.assertIn("velocity at point 100 ", msg)
            self.assertIn("not finite", msg)
            x = self.position_of(d, 100)
            self.assertIn("reference position (%.4g, %.4g, %.4g) m" % tuple(x), msg)
            self.assertEqual((g["step"], g["point"], g["quantity"]), (25, 100, "velocity"))
            self.assertEqual(g["last_good_step"], 24)
            with h5py.File(os.path.join(d, "fields.h5"), "r") as f:
                self.assertEqual(f["step_00000025"].attrs["diagnostic"], 1)
                self.assertEqual(f["step_00000024"].attrs["diagnostic"], 1)
                self.assertTrue(math.isnan(f["step_00000025/velocity"][100][0]))
                good = f["step_00000024/velocity"][()]
                self.assertTrue((good == good).all())  # no NaN in the last good state
                self.assertNotIn("diagnostic", f["step_00000020"].attrs)  # regular snapshot
            h = ir.history(d)
            self.assertEqual(list(h["step"]), list(range(25)))  # steps 0..24 all kept

    def test_nan_same_message_on_two_ranks(self):
        with ir.tempdir() as d1, ir.tempdir() as d2:
            m1, _ = self.injected(d1, ["-icepd_inject_nan", "12"], point=7)
            m2, _ = self.injected(d2, ["-icepd_inject_nan", "12"], ranks=2, point=7)
        # Same step, point and position; force magnitudes are printed to 3 digits and agree.
        self.assertEqual(m1, m2)

    def test_runaway_kinetic_energy(self):
        with ir.tempdir() as d:
            msg, g = self.injected(d, ["-icepd_inject_runaway", "30"])
            self.assertIn("stopped the run at step 30", msg)
            self.assertIn("kinetic energy at point", msg)
            self.assertIn("exceeds 1000 x max(|E0|, |W_ext|)", msg)
            self.assertEqual(g["quantity"], "kinetic energy")

    def test_step_length(self):
        # The same injection (10 m/s, 0.02 dx per step) with the step guard at 0.01 dx.
        with ir.tempdir() as d:
            msg, g = self.injected(d, ["-icepd_inject_runaway", "30", "-icepd_guard_max_step",
                                       "0.01"])
            self.assertIn("step length at point", msg)
            self.assertRegex(msg, r"moves \|v\| dt = [0-9.e+]+ dx in one step")
            self.assertEqual(g["quantity"], "step length")


if __name__ == "__main__":
    unittest.main()
