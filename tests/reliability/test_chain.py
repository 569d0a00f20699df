"""jobs/slurm/chain.sbatch outside Slurm: a fake sbatch records the resubmission and icepd runs
directly (ICEPD_LAUNCH empty). A wall-time warning (SIGUSR1 to the job script) makes the run
checkpoint and the script resubmit itself; the resubmitted job continues with --restart latest
and completes; a complete run is never resubmitted."""
import os
import shutil
import signal
import tempfile
import unittest

import h5py
import numpy as np

import icepd_run as ir

SCRIPT = os.path.join(ir.JOBS, "slurm", "chain.sbatch")
SCENE = ir.scene_path("tests", "reliability", "scenes", "pmb-pull.yaml")


class ChainTest(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="icepd-chain-")
        self.calls = os.path.join(self.tmp, "sbatch-calls")
        self.fake = os.path.join(self.tmp, "fake-sbatch")
        with open(self.fake, "w") as f:
            f.write('#!/bin/bash\necho "$@" >> "%s"\necho "Submitted batch job 42"\n' % self.calls)
        os.chmod(self.fake, 0o755)
        self.env = {"ICEPD": ir.BIN, "ICEPD_LAUNCH": "", "ICEPD_SBATCH": self.fake,
                    "SLURM_JOB_ID": ""}
        self.out = os.path.join(self.tmp, "out")

    def tearDown(self):
        shutil.rmtree(self.tmp, ignore_errors=True)

    def submissions(self):
        if not os.path.exists(self.calls):
            return []
        with open(self.calls) as f:
            return [l.split() for l in f if l.strip()]

    def start_script(self, env):
        return ir.Background([], env=env,
                             argv=["/bin/bash", SCRIPT, SCENE, self.out, "--quiet"])

    def test_wall_time_warning_resubmits_until_complete(self):
        first = self.start_script(dict(self.env, ICEPD_TEST_STALL_AT_STEP="120"))
        self.assertTrue(first.wait_for("stalled at step 120"), first.text())
        first.signal(signal.SIGUSR1)  # what Slurm's --signal=B:USR1@120 does
        rc = first.wait()
        text = first.text()
        self.assertEqual(rc, 0, text)
        self.assertIn("stopped by SIGUSR1 at step 120", text)
        self.assertFalse(os.path.exists(os.path.join(self.out, "run.json")))
        calls = self.submissions()
        self.assertEqual(len(calls), 1, text)
        self.assertEqual(calls[0][-3:], [SCENE, self.out, "--quiet"])
        self.assertEqual(os.path.realpath(calls[0][-4]), os.path.realpath(SCRIPT))

        # The resubmitted job: continues from the checkpoint and completes.
        second = self.start_script(dict(self.env, ICEPD_CHAIN_COUNT="2"))
        rc = second.wait()
        text = second.text()
        self.assertEqual(rc, 0, text)
        self.assertIn("--restart latest", text)
        self.assertIn("run complete after 2 job(s)", text)
        self.assertEqual(len(self.submissions()), 1, "a complete run was resubmitted")
        with h5py.File(os.path.join(self.out, "history.h5"), "r") as f:
            np.testing.assert_array_equal(f["step"][()], np.arange(301))

        # A third submission of a finished chain does nothing.
        third = self.start_script(self.env)
        self.assertEqual(third.wait(), 0)
        self.assertIn("the run is complete", third.text())
        self.assertEqual(len(self.submissions()), 1)

    def test_failure_is_not_resubmitted(self):
        job = self.start_script(dict(self.env, ICEPD="/bin/false"))
        self.assertNotEqual(job.wait(), 0)
        self.assertIn("not resubmitting", job.text())
        self.assertEqual(self.submissions(), [])


if __name__ == "__main__":
    unittest.main()
