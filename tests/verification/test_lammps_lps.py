"""Cross-check of icepd's LPS and PMB against LAMMPS peri/lps and peri/pmb (Debian's lammps,
/usr/bin/lmp) on the same lattice, material and loading: a block clamped at x < 0.02 and
thrown with a uniform velocity, 200 steps of 1e-5 s, no failure.

LAMMPS scales the volume of bonds within half a lattice constant of the horizon,
V_j (delta + lc/2 - |xi|) / lc (in m, theta, the force and, for PMB, the bond force); icepd
does not. With the LAMMPS lattice constant set tiny (the scaling then applies to no bond) the
two codes integrate the same equations: displacements must agree to 1e-10 of the largest
displacement (round-off: LAMMPS integrates x, icepd u). With LAMMPS's own convention
(lc = dx) the difference is a model difference, reported and required to be visible
(> 1e-3) so the tight check is known to discriminate. See docs/validation.md."""

import os
import shutil
import subprocess
import unittest

import numpy as np

import icepd_run

LMP = "/usr/bin/lmp"
DECKS = os.path.join(icepd_run.SOURCE_DIR, "tests", "verification", "lammps")
E, RHO, DELTA, DX = 1.2e8, 900.0, 0.03015, 0.01
VELOCITY = (0.5, 0.2, -0.3)
STEPS, DT = 200, 1.0e-5


def write_data(path, position):
    """LAMMPS atom_style peri data file: id type volume density x y z (id = scene id + 1)."""
    lo, hi = position.min(axis=0) - DX, position.max(axis=0) + DX
    with open(path, "w") as f:
        f.write("icepd lattice\n\n%d atoms\n1 atom types\n\n" % len(position))
        for a, name in enumerate("xyz"):
            f.write("%.17g %.17g %slo %shi\n" % (lo[a], hi[a], name, name))
        f.write("\nAtoms # peri\n\n")
        for i, p in enumerate(position):
            f.write("%d 1 %.17g %.17g %.17g %.17g %.17g\n" % (i + 1, DX ** 3, RHO, *p))


def read_dump(path, n):
    """Positions and damage of the last snapshot of a sorted custom dump (id x y z damage)."""
    with open(path) as f:
        lines = f.read().splitlines()
    start = max(i for i, l in enumerate(lines) if l.startswith("ITEM: ATOMS")) + 1
    rows = np.array([[float(v) for v in l.split()] for l in lines[start:start + n]])
    assert rows.shape == (n, 5) and np.array_equal(rows[:, 0], np.arange(1, n + 1))
    return rows[:, 1:4], rows[:, 4]


def run_lammps(tmp, deck, position, lc, coeffs):
    data, dump = os.path.join(tmp, "block.data"), os.path.join(tmp, "dump-%g.txt" % lc)
    write_data(data, position)
    vars_ = dict(data=data, lc=lc, delta=DELTA, dt=DT, steps=STEPS, vx=VELOCITY[0],
                 vy=VELOCITY[1], vz=VELOCITY[2], clampx=0.02, dump=dump, **coeffs)
    cmd = [LMP, "-in", os.path.join(DECKS, deck), "-log", "none", "-screen", "none", "-nocite"]
    for k, v in vars_.items():
        cmd += ["-var", k, repr(v) if isinstance(v, float) else str(v)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=tmp)
    if proc.returncode != 0:
        raise AssertionError("lmp failed (%d): %s\n%s" % (proc.returncode, proc.stdout,
                                                          proc.stderr))
    x, damage = read_dump(dump, len(position))
    return x - position, damage


@unittest.skipUnless(os.path.exists(LMP), "LAMMPS not installed (/usr/bin/lmp missing): "
                     "install Debian's lammps package to run the PERI cross-check")
class LammpsPeriCrossCheck(unittest.TestCase):
    def compare(self, scene_name, deck, coeffs):
        scene = icepd_run.scene_path("tests", "scenes", "verification", scene_name)
        with icepd_run.tempdir() as tmp:
            icepd_run.run(scene, os.path.join(tmp, "icepd"))
            ours = icepd_run.last_snapshot(os.path.join(tmp, "icepd"))
            self.assertEqual(ours["step"], STEPS)
            position, u = ours["position"], ours["displacement"]
            self.assertEqual(np.count_nonzero(ours["damage"]), 0)
            umax = np.abs(u).max()
            self.assertGreater(umax, 1e-5)  # the block moved
            u_same, damage = run_lammps(tmp, deck, position, 1e-7, coeffs)
            self.assertEqual(np.count_nonzero(damage), 0, "LAMMPS broke bonds")
            same = np.abs(u_same - u).max() / umax
            u_lammps, _ = run_lammps(tmp, deck, position, DX, coeffs)
            convention = np.abs(u_lammps - u).max() / umax
        print("%s: max|u| = %.4e m; max|u_lammps - u_icepd| / max|u| = %.2e (no volume "
              "scaling), %.2e (LAMMPS near-horizon scaling)" % (scene_name, umax, same,
                                                                convention))
        self.assertLess(same, 1e-10)
        self.assertGreater(convention, 1e-3)

    def test_lps_against_peri_lps(self):
        nu = 0.3
        k, g = E / (3 * (1 - 2 * nu)), E / (2 * (1 + nu))
        self.compare("lps-lammps-block.yaml", "lps-block.in", dict(K=k, G=g))

    def test_pmb_against_peri_pmb(self):
        k = E / (3 * (1 - 2 * 0.25))
        self.compare("pmb-lammps-block.yaml", "pmb-block.in",
                     dict(c=18 * k / (np.pi * DELTA ** 4)))


if __name__ == "__main__":
    unittest.main()
