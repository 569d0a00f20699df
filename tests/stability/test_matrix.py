"""The stiff-and-extreme stability matrix (tools/icepd-stability-matrix, ~40 s): every case
either ran to the end with a bounded energy-balance error and no NaN, or was refused up front
(exit 2) with a one-line reason. A guard stop, a crash or an unbounded energy error fails."""

import json
import os
import tempfile
import unittest

import icepd_run as ir

TOOL = os.path.join(ir.SOURCE_DIR, "tools", "icepd-stability-matrix")


class Matrix(unittest.TestCase):
    def test_every_case_ran_bounded_or_was_refused_with_reason(self):
        with tempfile.TemporaryDirectory(prefix="icepd-matrix-") as d:
            out = os.path.join(d, "matrix.json")
            p = ir.tool(TOOL, "--icepd", ir.BIN, "--json", out, timeout=900)
            print(p.stdout[-3000:])
            with open(out) as f:
                rows = json.load(f)["rows"]
        self.assertGreaterEqual(len(rows), 30)
        for r in rows:
            with self.subTest(case=r["name"]):
                self.assertIn(r["outcome"], ("ran, bounded", "refused with reason"), r)
                self.assertTrue(r["pass"], r)
                if r["outcome"] == "refused with reason":
                    self.assertIn("key '", r["reason"])  # names the offending key
                else:
                    self.assertLessEqual(r["energy_balance_error"], r["bound"])
                if r["name"].startswith("singular shape tensor"):
                    # The refusal says why no term sets a limit: all points unsupported.
                    self.assertIn("unsupported", r["reason"])
                    self.assertIn("correspondence:ice", r["reason"])
        self.assertEqual(p.returncode, 0, p.stderr)
        names = {r["name"] for r in rows}
        for must in ("E=1e6 Pa", "E=200e9 Pa", "rho=100 kg/m^3", "rho=20000 kg/m^3",
                     "delta/dx=2", "delta/dx=5", "pile 0.001 m/s", "pile 20 m/s"):
            self.assertIn(must, names)


if __name__ == "__main__":
    unittest.main()
