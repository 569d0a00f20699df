"""Checkpoint/restart: an interrupted and restarted run ends with the same fields and history as
an uninterrupted one, on the same or a different rank count; a kill while a checkpoint is being
written leaves the previous one usable; SIGTERM/SIGUSR1 checkpoint and stop cleanly."""
import json
import os
import shlex
import shutil
import signal
import tempfile
import unittest

import h5py
import numpy as np

import icepd_run as ir

# 300 steps, checkpoint every 50, keep 2
SCENE = ir.scene_path("tests", "reliability", "scenes", "pmb-pull.yaml")
EXIT_CHECKPOINTED = 75


# History columns integrated over time by the energy ledger and the material terms: they carry
# state beyond u, v and bond_intact, which their owners hand to the checkpoint
# (ForceTerm::checkpoint_state / restore_checkpoint_state, EnergyLedger::state / restore and the
# ledger's per-point trapezoid nodes). test_energy_ledger_columns_survive_restart checks them.
LEDGER_COLUMNS = {"external_work", "dissipated_energy", "energy_balance_error"}


def history(path):
    with h5py.File(path, "r") as f:
        out = {}
        f.visititems(lambda name, obj: out.__setitem__(name, obj[()])
                     if isinstance(obj, h5py.Dataset) else None)
        return out


def fields(path):
    """{(group, dataset): array} of every snapshot."""
    out = {}
    with h5py.File(path, "r") as f:
        for g in f:
            if g.startswith("step_"):
                for d in f[g]:
                    out[(g, d)] = f[g][d][()]
                out[(g, "@time")] = f[g].attrs["time"]
    return out


class RestartTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="icepd-restart-")
        cls.ref = os.path.join(cls.tmp, "reference")
        r = ir.icepd(["run", SCENE, "-o", cls.ref, "--quiet"], ranks=2)
        if r.returncode != 0:
            raise RuntimeError("reference run failed:\n" + r.stdout + r.stderr)
        cls.ref_history = history(os.path.join(cls.ref, "history.h5"))
        cls.ref_fields = fields(os.path.join(cls.ref, "fields.h5"))

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def assert_same_as_reference(self, out, bitwise_history, columns=None):
        got_fields = fields(os.path.join(out, "fields.h5"))
        self.assertEqual(sorted(got_fields), sorted(self.ref_fields))
        for key, ref in self.ref_fields.items():
            # Fields are partition independent: bitwise on any rank count.
            self.assertTrue(np.array_equal(got_fields[key], ref), f"field {key} differs")
        got = history(os.path.join(out, "history.h5"))
        self.assertEqual(sorted(got), sorted(self.ref_history))
        # Every step sampled exactly once across the seam.
        np.testing.assert_array_equal(got["step"], np.arange(301))
        for name, ref in self.ref_history.items():
            if (name in LEDGER_COLUMNS) != (columns == "ledger"):
                continue
            self.assertEqual(got[name].shape, ref.shape, name)
            if bitwise_history:
                self.assertTrue(np.array_equal(got[name], ref), f"history {name} differs")
            else:  # reductions over a different rank count differ in the last bits
                np.testing.assert_allclose(got[name], ref, rtol=1e-12, atol=0, err_msg=name)
        self.assertTrue(os.path.exists(os.path.join(out, "run.json")))

    def interrupted_run(self, name, env, marker):
        """Start a 2-rank run, wait for the test hook's marker, SIGKILL the whole job."""
        out = os.path.join(self.tmp, name)
        job = ir.Background(["run", SCENE, "-o", out, "--quiet"], ranks=2, env=env)
        found = job.wait_for(marker)
        job.kill_group()
        self.assertTrue(found, "marker not seen:\n" + job.text())
        self.assertFalse(os.path.exists(os.path.join(out, "run.json")))
        return out

    def test_sigkill_then_restart_on_2_1_and_3_ranks(self):
        out = self.interrupted_run("killed", {"ICEPD_TEST_STALL_AT_STEP": "180"},
                                   "stalled at step 180")
        names = sorted(os.listdir(out))
        self.assertIn("checkpoint-00000150.h5", names)  # keep 2: 100 and 150
        self.assertIn("checkpoint-00000100.h5", names)
        self.assertNotIn("checkpoint-00000050.h5", names)
        # The killed run had sampled past the checkpoint: the restart must drop those rows.
        with h5py.File(os.path.join(out, "history.h5"), "r") as f:
            self.assertGreater(f["step"][-1], 150)
        for ranks in (2, 1, 3):
            with self.subTest(ranks=ranks):
                copy = out + f"-np{ranks}"
                shutil.copytree(out, copy)
                r = ir.icepd(["run", SCENE, "-o", copy, "--quiet", "--restart", "latest"], ranks=ranks)
                self.assertEqual(r.returncode, 0, r.stdout + r.stderr)
                self.assert_same_as_reference(copy, bitwise_history=(ranks == 2))

    def test_energy_ledger_columns_survive_restart(self):
        out = self.interrupted_run("killed-ledger", {"ICEPD_TEST_STALL_AT_STEP": "180"},
                                   "stalled at step 180")
        # Bonds break before the checkpoint at 150, so dissipated_energy carries real state.
        with h5py.File(os.path.join(self.ref, "history.h5"), "r") as f:
            self.assertGreater(f["dissipated_energy"][150], 0.0)
            self.assertGreater(abs(f["external_work"][150]), 0.0)
        for ranks in (2, 1, 3):
            with self.subTest(ranks=ranks):
                copy = out + f"-np{ranks}"
                shutil.copytree(out, copy)
                r = ir.icepd(["run", SCENE, "-o", copy, "--quiet", "--restart", "latest"],
                             ranks=ranks)
                self.assertEqual(r.returncode, 0, r.stdout + r.stderr)
                self.assert_same_as_reference(copy, bitwise_history=(ranks == 2),
                                              columns="ledger")
                with open(os.path.join(copy, "run.json")) as f:
                    got = json.load(f)
                with open(os.path.join(self.ref, "run.json")) as f:
                    ref = json.load(f)
                # The run's maximum balance error spans both sides of the seam.
                if ranks == 2:
                    self.assertEqual(got["energy_balance_error"], ref["energy_balance_error"])
                else:
                    np.testing.assert_allclose(got["energy_balance_error"],
                                               ref["energy_balance_error"], rtol=1e-12, atol=0)

    def test_per_point_term_state_larger_than_an_attribute(self):
        # 10,800 correspondence points: the term's per-point state (86 KB) exceeds HDF5's 64 KiB
        # attribute limit, which made the paper plate's first checkpoint abort the run.
        scene = ir.scene_path("tests", "reliability", "scenes", "corr-plate.yaml")
        ref = os.path.join(self.tmp, "corr-reference")
        r = ir.icepd(["run", scene, "-o", ref, "--quiet"], ranks=2)
        self.assertEqual(r.returncode, 0, r.stdout + r.stderr)
        self.assertIn("checkpoint-00000004.h5", os.listdir(ref))
        out = os.path.join(self.tmp, "corr-killed")
        job = ir.Background(["run", scene, "-o", out, "--quiet"], ranks=2,
                            env={"ICEPD_TEST_STALL_AT_STEP": "5"})
        found = job.wait_for("stalled at step 5")
        job.kill_group()
        self.assertTrue(found, "marker not seen:\n" + job.text())
        r = ir.icepd(["run", scene, "-o", out, "--quiet", "--restart", "latest"], ranks=1)
        self.assertEqual(r.returncode, 0, r.stdout + r.stderr)
        want, got = fields(os.path.join(ref, "fields.h5")), fields(os.path.join(out, "fields.h5"))
        self.assertEqual(sorted(got), sorted(want))
        for key, value in want.items():
            self.assertTrue(np.array_equal(got[key], value), f"field {key} differs")

    def test_kill_while_writing_checkpoint_keeps_previous(self):
        out = self.interrupted_run("killed-writing", {"ICEPD_TEST_CHECKPOINT_STALL_AT": "150"},
                                   "checkpoint stalled before rename at step 150")
        names = sorted(os.listdir(out))
        self.assertIn("checkpoint-00000150.h5.tmp", names)  # finished but never renamed
        self.assertNotIn("checkpoint-00000150.h5", names)
        self.assertIn("checkpoint-00000100.h5", names)
        r = ir.icepd(["run", SCENE, "-o", out, "--restart", "latest"], ranks=2)
        self.assertEqual(r.returncode, 0, r.stdout + r.stderr)
        self.assertIn("restarting from " + os.path.join(out, "checkpoint-00000100.h5"),
                      r.stdout)
        self.assertNotIn("checkpoint-00000150.h5.tmp", os.listdir(out))
        self.assert_same_as_reference(out, bitwise_history=True)

    def check_signal_stop(self, ranks, sig, name):
        out = os.path.join(self.tmp, name)
        job = ir.Background(["run", SCENE, "-o", out, "--quiet"], ranks=ranks,
                            env={"ICEPD_TEST_STALL_AT_STEP": "120"})
        self.assertTrue(job.wait_for("stalled at step 120"), job.text())
        job.signal(sig)
        rc = job.wait()
        text = job.text()
        self.assertEqual(rc, EXIT_CHECKPOINTED, text)
        self.assertIn(f"stopped by {signal.Signals(sig).name} at step 120", text)
        self.assertTrue(os.path.exists(os.path.join(out, "checkpoint-00000120.h5")))
        self.assertFalse(os.path.exists(os.path.join(out, "run.json")))
        lines = [l for l in text.splitlines() if "continue with" in l]
        self.assertEqual(len(lines), 1, text)
        argv = shlex.split(lines[0].split(": ", 2)[2])
        self.assertEqual(argv[0], ir.BIN)
        self.assertEqual(argv[-2:], ["--restart", "latest"])
        # Continue exactly as told (here on 2 ranks).
        r = ir.icepd(argv[1:], ranks=2)
        self.assertEqual(r.returncode, 0, r.stdout + r.stderr)
        self.assert_same_as_reference(out, bitwise_history=(ranks == 2))

    def test_sigterm_checkpoints_and_exits_with_continue_message(self):
        self.check_signal_stop(None, signal.SIGTERM, "sigterm")

    def test_sigusr1_to_mpirun_stops_every_rank(self):
        self.check_signal_stop(2, signal.SIGUSR1, "sigusr1")

    def test_restart_refuses_another_scene_and_allows_longer_end(self):
        src = os.path.join(self.tmp, "for-refusal")
        shutil.copytree(self.ref, src)
        before = ir.tree_hashes(src)
        r = ir.icepd(["run", SCENE, "-o", src, "--restart", "latest",
                     "--set", "materials.ice.density=910"])
        self.assertEqual(r.returncode, 2, r.stdout + r.stderr)
        err = [l for l in r.stderr.splitlines() if l.strip()]
        self.assertEqual(len(err), 1, r.stderr)
        self.assertIn("different scene", err[0])
        self.assertIn("materials.ice.density", err[0])
        self.assertIn("is 900.0 there and 910.0 here", err[0])  # resolved values, both sides
        self.assertEqual(ir.tree_hashes(src), before, "a refused restart touched the outputs")
        r = ir.icepd(["run", SCENE, "-o", src, "--restart", "latest", "--overwrite"])
        self.assertNotEqual(r.returncode, 0)
        self.assertEqual(ir.tree_hashes(src), before)
        # Extending the run is allowed: continue from step 300 to 350.
        r = ir.icepd(["run", SCENE, "-o", src, "--quiet", "--restart", "latest",
                     "--set", "time.steps=350"], ranks=2)
        self.assertEqual(r.returncode, 0, r.stdout + r.stderr)
        got = history(os.path.join(src, "history.h5"))
        np.testing.assert_array_equal(got["step"], np.arange(351))
        for name, ref in self.ref_history.items():
            if name not in LEDGER_COLUMNS:
                self.assertTrue(np.array_equal(got[name][:301], ref), name)


if __name__ == "__main__":
    unittest.main()
