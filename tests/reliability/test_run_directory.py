"""Nothing of a run destroyed (docs/reliability.md): a refused restart leaves the directory
byte-identical; --overwrite removes every artefact of the previous run (and nothing else); a
second run into a directory in use is refused naming the first's pid and host; `-o ""` is an
error; a damaged checkpoint is refused by its checksum."""
import os
import shutil
import socket
import tempfile
import unittest

import h5py
import numpy as np

import icepd_run as ir

SCENE = ir.scene_path("tests", "reliability", "scenes", "pmb-pull.yaml")  # 300 steps, ckpt 50
CASE_TIMEOUT = 120


class RunDirectoryTest(ir.ReferenceRunTest):
    SCENE = SCENE
    PREFIX = "icepd-rundir-"

    def refused(self, args, ranks=2, rc=2):
        """Runs icepd ARGS; checks: exit rc, one error line; returns that line."""
        r = ir.icepd(args, ranks=ranks, timeout=CASE_TIMEOUT)
        text = r.stdout + r.stderr
        self.assertEqual(r.returncode, rc, text)
        lines = ir.error_lines(text)
        self.assertEqual(len(lines), 1, text)
        self.assertNotIn("PETSC ERROR", text)
        self.assertNotIn("MPI_ABORT", text)
        return lines[0]

    def test_restart_with_a_checkpoint_of_another_run_changes_nothing(self):
        # Same scene, another sampling: the checkpoint's history rows do not match the
        # directory's; refused before history.h5 (301 rows) is cut.
        other = os.path.join(self.tmp, "other")
        ir.run(SCENE, other, ranks=1, args=["--set", "output.history_every=2"])
        before = ir.tree_hashes(other)
        line = self.refused(["run", SCENE, "-o", other, "--quiet", "--restart",
                             os.path.join(self.ref, "checkpoint-00000250.h5")])
        self.assertIn("expects 250", line)
        self.assertEqual(ir.tree_hashes(other), before)

    def test_restart_from_a_checkpoint_with_a_nan_time_changes_nothing(self):
        out = self.copy_of_reference("nan-time")
        with h5py.File(os.path.join(out, "checkpoint-00000300.h5"), "r+") as f:
            f.attrs["time"] = float("nan")
        before = ir.tree_hashes(out)
        for ranks in (1, 2):
            with self.subTest(ranks=ranks):
                line = self.refused(["run", SCENE, "-o", out, "--quiet", "--restart", "latest"],
                                    ranks=ranks)
                self.assertIn("invalid header", line)
                self.assertIn("time nan", line)
                self.assertEqual(ir.tree_hashes(out), before)

    def test_flipped_bit_in_a_checkpoint_is_refused(self):
        for dataset, index in (("displacement", (17, 0)), ("velocity", (3, 2)),
                               ("bond_intact", (1000,)), ("family_size", (5,))):
            with self.subTest(dataset=dataset):
                out = self.copy_of_reference("flip-" + dataset)
                ckpt = os.path.join(out, "checkpoint-00000300.h5")
                with h5py.File(ckpt, "r+") as f:
                    d = f[dataset]
                    value = d[index]
                    if d.dtype == np.float64:
                        bits = np.array(value, dtype=np.float64).view(np.uint64) ^ np.uint64(1 << 52)
                        d[index] = bits.view(np.float64)  # one exponent bit
                    else:
                        d[index] = value ^ 1
                before = ir.tree_hashes(out)
                line = self.refused(["run", SCENE, "-o", out, "--quiet", "--restart", ckpt])
                self.assertIn("/%s does not match its checksum" % dataset, line)
                self.assertEqual(ir.tree_hashes(out), before)
        # The undamaged file restarts (the checksum is partition independent: 1 rank reads
        # what 2 wrote).
        out = self.copy_of_reference("intact")
        r = ir.icepd(["run", SCENE, "-o", out, "--quiet", "--restart",
                      os.path.join(out, "checkpoint-00000250.h5")], ranks=1, timeout=600)
        self.assertEqual(r.returncode, 0, r.stdout + r.stderr)

    def test_overwrite_removes_every_artefact_of_the_previous_run(self):
        out = self.copy_of_reference("overwrite")
        for name in ("guard.json", "checkpoint-00000290.h5.tmp", "notes.txt"):
            with open(os.path.join(out, name), "w") as f:
                f.write("x")
        r = ir.icepd(["run", SCENE, "-o", out, "--quiet", "--overwrite",
                      "--set", "time.steps=120"], ranks=2, timeout=600)
        self.assertEqual(r.returncode, 0, r.stdout + r.stderr)
        names = sorted(os.listdir(out))
        # The old run's 250 and 300 are gone; the new run's own rotation kept 50 and 100.
        self.assertEqual([n for n in names if n.startswith("checkpoint")],
                         ["checkpoint-00000050.h5", "checkpoint-00000100.h5"])
        self.assertNotIn("guard.json", names)
        self.assertIn("notes.txt", names)  # not icepd's: never removed
        self.assertNotIn(".icepd.lock", names)  # released at the end
        with h5py.File(os.path.join(out, "history.h5"), "r") as f:
            self.assertEqual(f["step"][-1], 120)

    def test_a_directory_with_only_checkpoints_holds_a_run(self):
        out = os.path.join(self.tmp, "only-ckpt")
        os.makedirs(out)
        shutil.copy(os.path.join(self.ref, "checkpoint-00000300.h5"), out)
        before = ir.tree_hashes(out)
        line = self.refused(["run", SCENE, "-o", out, "--quiet"])
        self.assertIn("already holds a run (checkpoint-00000300.h5)", line)
        self.assertEqual(ir.tree_hashes(out), before)

    def test_a_directory_holding_a_run_is_refused_before_the_set_up(self):
        # Not --quiet: a run prints its points, bonds and set-up lines once the solver is built.
        # Refused before that, none of them appears (issue 16: the refusal came after a set-up
        # that can take minutes), and the directory is untouched.
        before = ir.tree_hashes(self.ref)
        r = ir.icepd(["run", SCENE, "-o", self.ref], ranks=2, timeout=CASE_TIMEOUT)
        text = r.stdout + r.stderr
        self.assertEqual(r.returncode, 2, text)
        self.assertEqual(len(ir.error_lines(text)), 1, text)
        self.assertIn("already holds a run (history.h5)", text)
        for report_line in ("points", "bonds", "set-up"):
            self.assertNotRegex(r.stdout, r"(?m)^%s\s" % report_line)
        self.assertEqual(ir.tree_hashes(self.ref), before)

    def test_second_run_into_a_directory_in_use_is_refused(self):
        out = os.path.join(self.tmp, "busy")
        job = ir.Background(["run", SCENE, "-o", out, "--quiet"], ranks=2,
                            env={"ICEPD_TEST_STALL_AT_STEP": "60"})
        try:
            self.assertTrue(job.wait_for("stalled at step 60"), job.text())
            before = ir.tree_hashes(out)
            for args in ([], ["--overwrite"], ["--restart", "latest"]):
                with self.subTest(args=args):
                    line = self.refused(["run", SCENE, "-o", out, "--quiet", *args])
                    self.assertIn("is in use by icepd pid ", line)
                    self.assertIn("on host " + socket.gethostname(), line)
                    pid = int(line.split("pid ")[1].split()[0])
                    self.assertIn(pid, job.session_pids())
                    self.assertEqual(ir.tree_hashes(out), before)
        finally:
            job.kill_group()
        # A killed run's lock dies with it: the directory can be continued.
        r = ir.icepd(["run", SCENE, "-o", out, "--quiet", "--restart", "latest"], ranks=2,
                     timeout=600)
        self.assertEqual(r.returncode, 0, r.stdout + r.stderr)

    def test_empty_output_directory_is_an_error(self):
        cwd = tempfile.mkdtemp(dir=self.tmp)
        r = ir.subprocess.run(ir.command(["run", SCENE, "-o", "", "--quiet"]), cwd=cwd,
                              capture_output=True, text=True, env=ir.MPI_ENV,
                              timeout=CASE_TIMEOUT)
        self.assertEqual(r.returncode, 2, r.stdout + r.stderr)
        self.assertIn("-o expects a directory", r.stderr)
        self.assertEqual(os.listdir(cwd), [])  # no out/<name>


if __name__ == "__main__":
    unittest.main()
