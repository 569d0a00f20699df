"""A failure on one rank ends every rank within seconds, with one `icepd: error:` line naming
the rank and the cause, a non-zero exit, no PETSc error block and no MPI_ABORT banner; the last
complete checkpoint stays valid and restarts bitwise (docs/reliability.md, "Collective
failure"). Faults are injected with the test hook ICEPD_TEST_FAULT=SITE:RANK:N (rhs: the N-th
force evaluation; write: the checkpoint of step N, inside its collective write; rhs-early: the
N-th force evaluation before its ghost exchange, so the other ranks wait where the failing one
never comes; h5-prepare: the N-th collective HDF5 transfer, before the call), or are real: a full tmpfs as the output directory, bad PETSc options."""
import os
import shutil
import subprocess
import tempfile
import time
import unittest

import h5py
import numpy as np

import icepd_run as ir

# 300 steps, history every step, fields every 50, checkpoint every 50 (keep 2)
SCENE = ir.scene_path("tests", "reliability", "scenes", "pmb-pull.yaml")
CASE_TIMEOUT = 120  # per case; a hang is a failure, not a stuck ctest
QUICK = 60  # seconds a failing run may take on the loaded shared box (it takes ~2)


def datasets(path):
    out = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda name, obj: out.__setitem__(name, obj[()])
                     if isinstance(obj, h5py.Dataset) else None)
    return out


class CollectiveFailureTest(ir.ReferenceRunTest):
    SCENE = SCENE
    PREFIX = "icepd-collective-"

    def failing_run(self, out, env=None, args=(), ranks=2, want_rc=1):
        """Runs icepd, returns (text, seconds); checks the failure contract."""
        start = time.time()
        r = ir.icepd(["run", SCENE, "-o", out, "--quiet", *args], ranks=ranks, env=env,
                     timeout=CASE_TIMEOUT)
        took = time.time() - start
        text = r.stdout + r.stderr
        self.assertEqual(r.returncode, want_rc, text)
        self.assertEqual(len(ir.error_lines(text)), 1, text)
        self.assertNotIn("PETSC ERROR", text)
        self.assertNotIn("MPI_ABORT", text)
        self.assertLess(took, QUICK, text)
        return text, took

    def assert_restart_bitwise(self, out, expect_from):
        r = ir.icepd(["run", SCENE, "-o", out, "--quiet", "--restart", "latest"], ranks=2,
                     timeout=600)
        self.assertEqual(r.returncode, 0, r.stdout + r.stderr)
        for name in ("history.h5", "fields.h5"):
            want = datasets(os.path.join(self.ref, name))
            got = datasets(os.path.join(out, name))
            self.assertEqual(sorted(got), sorted(want), name)
            for key, value in want.items():
                self.assertTrue(np.array_equal(got[key], value), f"{name}:{key} differs")
        self.assertIn(f"restarting from {os.path.join(out, f'checkpoint-{expect_from:08d}.h5')}",
                      r.stdout)

    def test_rhs_failure_on_rank_1_ends_both_ranks(self):
        out = os.path.join(self.tmp, "rhs")
        text, _ = self.failing_run(out, env={"ICEPD_TEST_FAULT": "rhs:1:120"})
        line = ir.error_lines(text)[0]
        self.assertIn("rank 1 of 2", line)
        self.assertIn("force evaluation 120 failed", line)
        self.assertFalse(os.path.exists(os.path.join(out, "run.json")))
        self.assertIn("checkpoint-00000100.h5", os.listdir(out))
        self.assert_restart_bitwise(out, 100)

    def test_write_failure_on_rank_0_keeps_the_last_checkpoint(self):
        out = os.path.join(self.tmp, "write")
        text, _ = self.failing_run(out, env={"ICEPD_TEST_FAULT": "write:0:150"})
        line = ir.error_lines(text)[0]
        self.assertIn("rank 0 of 2", line)
        self.assertIn("checkpoint-00000150.h5.tmp", line)
        self.assertIn("No space left on device", line)
        self.assertIn("checkpoint-00000100.h5' is intact", line)
        names = os.listdir(out)
        self.assertNotIn("checkpoint-00000150.h5.tmp", names)  # removed, space given back
        self.assertNotIn("checkpoint-00000150.h5", names)
        self.assert_restart_bitwise(out, 100)

    def test_rhs_failure_on_one_rank_and_write_failure_on_the_other(self):
        # Rank 1 fails in the RHS of step 150, rank 0 would fail in the collective write of
        # the checkpoint at step 150: whichever comes first, one message, both ranks gone.
        out = os.path.join(self.tmp, "both")
        text, _ = self.failing_run(out, env={"ICEPD_TEST_FAULT": "rhs:1:150,write:0:150"})
        self.assertIn("rank 1 of 2", ir.error_lines(text)[0])
        self.assertEqual(sorted(n for n in os.listdir(out) if n.startswith("checkpoint")),
                         ["checkpoint-00000050.h5", "checkpoint-00000100.h5"])
        self.assert_restart_bitwise(out, 100)

    def test_both_ranks_fail_in_the_same_rhs(self):
        out = os.path.join(self.tmp, "rhs-both")
        text, _ = self.failing_run(out, env={"ICEPD_TEST_FAULT": "rhs:0:77,rhs:1:77"})
        line = ir.error_lines(text)[0]
        self.assertIn("rank 0 of 2", line)
        self.assertIn("(and 1 other rank failed)", line)

    def test_failure_that_skips_a_collective_aborts_within_the_timeout(self):
        # Rank 1 fails before the ghost exchange: rank 0 waits in it and never reaches the
        # agreement. Rank 1 gives up after ICEPD_FAILURE_TIMEOUT, prints its one line and
        # aborts the job: here Open MPI's abort banner cannot be avoided, a hang can.
        out = os.path.join(self.tmp, "early")
        start = time.time()
        r = ir.icepd(["run", SCENE, "-o", out, "--quiet"], ranks=2, timeout=CASE_TIMEOUT,
                     env={"ICEPD_TEST_FAULT": "rhs-early:1:40", "ICEPD_FAILURE_TIMEOUT": "2"})
        took = time.time() - start
        text = r.stdout + r.stderr
        self.assertNotEqual(r.returncode, 0, text)
        lines = ir.error_lines(text)
        self.assertEqual(len(lines), 1, text)
        self.assertIn("rank 1: force evaluation 40 failed", lines[0])
        self.assertIn("did not reach the error check within 2 s", lines[0])
        self.assertLess(took, QUICK, text)

    def test_failure_before_a_collective_hdf5_transfer_is_agreed_not_aborted(self):
        # h5-prepare: one rank's preparation of a collective H5Dwrite/H5Dread fails before
        # the call. The ranks agree on it first, so the others are never left inside HDF5's
        # MPI-IO: one line within seconds, no watchdog, no abort banner.
        env = {"ICEPD_FAILURE_TIMEOUT": "30"}
        for rank in (0, 1):
            with self.subTest(rank=rank, where="fields.h5 /position, the first write"):
                out = os.path.join(self.tmp, "h5-prepare-%d" % rank)
                text, took = self.failing_run(
                    out, env=dict(env, ICEPD_TEST_FAULT="h5-prepare:%d:1" % rank))
                line = ir.error_lines(text)[0]
                self.assertIn("rank %d of 2" % rank, line)
                self.assertIn("/position", line)
                self.assertIn("fields.h5", line)
                self.assertNotIn("did not reach the error check", line)
                self.assertLess(took, 25, text)  # not the 30 s watchdog
        # The checkpoint's collective read on restart: refused before anything is written.
        out = os.path.join(self.tmp, "h5-prepare-restart")
        shutil.copytree(self.ref, out)
        before = ir.tree_hashes(out)
        text, took = self.failing_run(
            out, env=dict(env, ICEPD_TEST_FAULT="h5-prepare:1:1"),
            args=["--restart", os.path.join(out, "checkpoint-00000250.h5")], want_rc=2)
        line = ir.error_lines(text)[0]
        self.assertIn("rank 1 of 2", line)
        self.assertIn("checkpoint-00000250.h5", line)
        self.assertLess(took, 25, text)
        self.assertEqual(ir.tree_hashes(out), before)

    def test_bad_petsc_options_are_one_input_error(self):
        cases = ((["-ts_type", "nosuch"], "nosuch"),
                 (["-ts_max_steps", "-1"], "-ts_max_steps"),
                 (["-ts_max_steps", "abc"], "abc"),
                 (["-ts_dt", "-1"], "-ts_dt"),
                 (["-ts_dt", "nan"], "-ts_dt"),
                 (["-ts_dt", "0"], "-ts_dt"))
        for opts, word in cases:
            for ranks in (1, 2):
                with self.subTest(opts=opts, ranks=ranks):
                    out = os.path.join(self.tmp, "petsc-%s-%s-%d" % (opts[0], opts[1], ranks))
                    text, _ = self.failing_run(out, args=opts, ranks=ranks, want_rc=2)
                    self.assertIn(word, ir.error_lines(text)[0])
                    self.assertFalse(os.path.exists(out), "output directory created")
        # A restart with a bad option leaves the run it would continue untouched.
        out = os.path.join(self.tmp, "petsc-restart")
        shutil.copytree(self.ref, out)
        before = ir.tree_hashes(out)
        self.failing_run(out, args=["--restart", "latest", "-ts_type", "nosuch"], want_rc=2)
        self.assertEqual(ir.tree_hashes(out), before)


class FullDiskTest(unittest.TestCase):
    """The output directory on a tiny tmpfs: the run fills it and must stop with one line."""

    def setUp(self):
        self.mnt = tempfile.mkdtemp(prefix="icepd-tmpfs-")

    def tearDown(self):
        subprocess.run(["umount", self.mnt], capture_output=True)
        shutil.rmtree(self.mnt, ignore_errors=True)

    def mount(self, size):
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=" + size, "tmpfs", self.mnt],
                           capture_output=True, text=True)
        if r.returncode != 0:
            self.skipTest("cannot mount a tmpfs here (needs root and CAP_SYS_ADMIN): " +
                          r.stderr.strip())

    def test_full_disk_ends_every_rank_with_one_line(self):
        for size in ("64k", "160k", "512k"):
            with self.subTest(size=size):
                self.mount(size)
                try:
                    out = os.path.join(self.mnt, "run")
                    start = time.time()
                    r = ir.icepd(["run", SCENE, "-o", out, "--quiet"], ranks=2,
                                 timeout=CASE_TIMEOUT)
                    took = time.time() - start
                    text = r.stdout + r.stderr
                    self.assertLess(took, QUICK, text)
                    self.assertNotIn("PETSC ERROR", text)
                    self.assertNotIn("MPI_ABORT", text)
                    if r.returncode == 0:  # it fit: nothing to check
                        continue
                    self.assertEqual(r.returncode, 1, text)
                    lines = ir.error_lines(text)
                    self.assertEqual(len(lines), 1, text)
                    self.assertTrue("No space left on device" in lines[0] or
                                    "not enough space" in lines[0], lines[0])
                    # Whatever checkpoint is there is complete and loads (restart elsewhere).
                    ckpts = sorted(n for n in os.listdir(out) if n.startswith("checkpoint"))
                    for n in ckpts:
                        self.assertFalse(n.endswith(".tmp"), ckpts)
                        with h5py.File(os.path.join(out, n), "r") as f:
                            self.assertEqual(f.attrs["complete"], 1)
                finally:
                    subprocess.run(["umount", self.mnt], capture_output=True)


if __name__ == "__main__":
    unittest.main()
