"""Performance tooling: tools/icepd-scaling's efficiencies from run.json files (synthetic runs
with known times), and the offline ghost model (tests/benchmarks/icepd_ghost_model) against
the ghosts the solver's Domain actually builds on 2 and 3 ranks (`icepd check`)."""

import csv
import json
import os
import re
import shutil
import subprocess
import tempfile
import unittest

import icepd_run as ir

SMALL_SCENE = """\
name: small
lattice: {spacing: 0.01, horizon_factor: 3.015}
materials:
  ice: {model: pmb, density: 900, youngs_modulus: 120e6}
bodies:
  - {name: b, material: ice, shape: {type: box, min: [0, 0, 0], max: [0.2, 0.1, 0.04]}}
time: {steps: 1}
"""


def write_run(case_dir, mode, ranks, points, steps, wall, cpu):
    os.makedirs(os.path.join(case_dir, "out"))
    with open(os.path.join(case_dir, "case.json"), "w") as f:
        json.dump({"mode": mode, "ranks": ranks}, f)
    with open(os.path.join(case_dir, "out", "run.json"), "w") as f:
        json.dump({"ranks": ranks, "points": points, "bonds": 10 * points, "steps": steps,
                   "wall_time_s": wall, "cpu_time_s": cpu}, f)


class ScalingTable(unittest.TestCase):
    def test_strong_and_weak_efficiencies(self):
        tmp = tempfile.mkdtemp(prefix="icepd-scaling-")
        try:
            # strong: 1 rank 1.0 s/step; 2 ranks 0.55 (eff 1/1.1); 4 ranks 0.3125 (eff 0.8).
            for r, t in ((1, 1.0), (2, 0.55), (4, 0.3125)):
                write_run(os.path.join(tmp, "strong-np%d" % r), "strong", r, 1000, 10,
                          10 * t, 5 * t)
            # weak: points per rank fixed; 2 ranks 1.25 s/step (eff 0.8).
            for r, t in ((1, 1.0), (2, 1.25)):
                write_run(os.path.join(tmp, "weak-np%d" % r), "weak", r, 1000 * r, 10,
                          10 * t, 10 * t)
            out = os.path.join(tmp, "table")
            p = ir.tool(os.path.join(ir.TOOLS, "icepd-scaling"), tmp, "--out", out, "--no-plot",
                        timeout=120)
            self.assertEqual(p.returncode, 0, p.stderr)
            with open(out + ".csv") as f:
                rows = {(r["mode"], int(r["ranks"])): r for r in csv.DictReader(f)}
            expect = {("strong", 1): 1.0, ("strong", 2): 1 / 1.1, ("strong", 4): 0.8,
                      ("weak", 1): 1.0, ("weak", 2): 0.8}
            self.assertEqual(set(rows), set(expect))
            for key, eff in expect.items():
                self.assertAlmostEqual(float(rows[key]["wall_efficiency"]), eff, places=9)
                self.assertAlmostEqual(float(rows[key]["cpu_efficiency"]), eff, places=9)
            self.assertAlmostEqual(float(rows[("strong", 4)]["cpu_s_per_step"]), 0.5 * 0.3125)
            self.assertIn("| strong | 2 |", open(out + ".md").read())
        finally:
            shutil.rmtree(tmp, ignore_errors=True)


class GhostModel(unittest.TestCase):
    def test_offline_ghost_counts_match_the_solver_domain(self):
        icepd = ir.BIN
        if not os.access(icepd, os.X_OK):
            self.skipTest("no icepd binary (ICEPD_BIN)")
        model = os.path.join(os.path.dirname(icepd), "tests", "benchmarks", "icepd_ghost_model")
        if not os.access(model, os.X_OK):
            self.skipTest("icepd_ghost_model not built (ICEPD_BENCHMARKS=OFF)")
        tmp = tempfile.mkdtemp(prefix="icepd-ghosts-")
        try:
            scene = os.path.join(tmp, "small.yaml")
            with open(scene, "w") as f:
                f.write(SMALL_SCENE)
            offline = subprocess.run([model, scene, "2", "3"], check=True, capture_output=True,
                                     text=True, env=ir.MPI_ENV, timeout=300).stdout
            rows = {int(r["parts"]): r for r in csv.DictReader(offline.splitlines())}
            for ranks in (2, 3):
                p = ir.icepd(["check", scene], ranks=ranks)
                self.assertEqual(p.returncode, 0, p.stderr)
                check = p.stdout
                m = re.search(r"ghosts (\d+) \(max (\d+) per rank\)", check)
                self.assertIsNotNone(m, check)
                total, peak = int(m.group(1)), int(m.group(2))
                self.assertGreater(total, 0)
                self.assertEqual(int(rows[ranks]["ghost_max"]), peak)
                self.assertAlmostEqual(float(rows[ranks]["ghost_mean"]) * ranks, total, places=6)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    unittest.main()
