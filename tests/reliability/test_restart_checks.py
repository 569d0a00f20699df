"""`icepd check --restart` checks the restart as `run --restart` would and writes nothing; a
damaged history.h5 or fields.h5 in the directory of a restart is refused with one line naming
the file, before anything in the directory is written (docs/reliability.md, "Restart")."""
import os
import shutil
import unittest

import h5py

import icepd_run as ir

SCENE = ir.scene_path("tests", "reliability", "scenes", "pmb-pull.yaml")  # 300 steps, ckpt 50
CASE_TIMEOUT = 120


def damage_header(path):
    """Overwrite the first 4 KiB (the superblock and the root group's header) with junk."""
    size = os.path.getsize(path)
    with open(path, "r+b") as f:
        f.write(bytes((37 * k + 11) % 256 for k in range(min(4096, size))))


def truncate_half(path):
    with open(path, "r+b") as f:
        f.truncate(os.path.getsize(path) // 2)


class RestartChecksTest(ir.ReferenceRunTest):
    SCENE = SCENE
    PREFIX = "icepd-restart-checks-"

    def refused(self, args, ranks, rc=2):
        """icepd ARGS on `ranks`: exit rc, exactly one error line, no HDF5 error stack, no
        PETSc block, no abort banner; returns the line."""
        r = ir.icepd(args, ranks=ranks, timeout=CASE_TIMEOUT)
        text = r.stdout + r.stderr
        self.assertEqual(r.returncode, rc, text)
        lines = ir.error_lines(text)
        self.assertEqual(len(lines), 1, text)
        for noise in ("HDF5-DIAG", "PETSC ERROR", "MPI_ABORT"):
            self.assertNotIn(noise, text)
        return lines[0]

    def test_check_restart_reports_where_it_would_resume_and_writes_nothing(self):
        out = self.copy_of_reference("check-ok")
        before = ir.tree_hashes(out)
        ckpt = os.path.join(out, "checkpoint-00000250.h5")
        for ranks in (None, 2):
            with self.subTest(ranks=ranks):
                r = ir.icepd(["check", SCENE, "-o", out, "--restart", ckpt], ranks=ranks,
                             timeout=CASE_TIMEOUT)
                text = r.stdout + r.stderr
                self.assertEqual(r.returncode, 0, text)
                self.assertEqual(ir.error_lines(text), [], text)
                self.assertIn("restart      would resume from %s (step 250, t = " % ckpt, r.stdout)
                self.assertIn("history.h5 keeps 250 rows", r.stdout)
                # The estimate times the 50 steps the restart would take.
                est = [l for l in r.stdout.splitlines() if l.startswith("estimate")]
                self.assertEqual(len(est), 1, r.stdout)
                self.assertIn("measured", est[0])
                self.assertEqual(ir.tree_hashes(out), before)
        # latest: the checkpoint at the scene's last step, so no step is left to time.
        r = ir.icepd(["check", SCENE, "-o", out, "--restart", "latest"], ranks=2,
                     timeout=CASE_TIMEOUT)
        self.assertEqual(r.returncode, 0, r.stdout + r.stderr)
        self.assertIn("would resume from %s" % os.path.join(out, "checkpoint-00000300.h5"),
                      r.stdout)
        self.assertIn("estimate     not measured: the checkpoint is at step 300", r.stdout)
        self.assertEqual(ir.tree_hashes(out), before)

    def test_check_restart_refuses_what_run_refuses(self):
        out = self.copy_of_reference("check-refused")
        before = ir.tree_hashes(out)
        for ranks in (None, 2):
            with self.subTest(ranks=ranks, case="other scene"):
                line = self.refused(["check", SCENE, "-o", out, "--restart", "latest",
                                     "--set", "materials.ice.density=910"], ranks)
                self.assertIn("was written for a different scene", line)
                self.assertIn("materials.ice.density", line)
            with self.subTest(ranks=ranks, case="no checkpoint"):
                empty = os.path.join(self.tmp, "empty-%s" % ranks)
                os.makedirs(empty, exist_ok=True)
                line = self.refused(["check", SCENE, "-o", empty, "--restart", "latest"], ranks)
                self.assertIn("--restart latest: no checkpoint", line)
                self.assertEqual(os.listdir(empty), [])
            with self.subTest(ranks=ranks, case="another run's directory"):
                # The checkpoint of a run that sampled history every step, checked against
                # a directory whose history.h5 has another row count.
                other = os.path.join(self.tmp, "other-%s" % ranks)
                shutil.copytree(self.ref, other)
                with h5py.File(os.path.join(other, "history.h5"), "r+") as f:
                    for name in list(f.keys()):
                        f[name].resize(100, axis=0)
                line = self.refused(["check", SCENE, "-o", other, "--restart", "latest"], ranks)
                self.assertIn("history.h5 has 100 rows", line)
        self.assertEqual(ir.tree_hashes(out), before)

    def test_damaged_history_or_fields_refuses_the_restart_with_one_line(self):
        for name in ("history.h5", "fields.h5"):
            for how, damage in (("header", damage_header), ("truncated", truncate_half)):
                for command in ("run", "check"):
                    for ranks in (None, 2):
                        with self.subTest(file=name, damage=how, command=command, ranks=ranks):
                            out = self.copy_of_reference(
                                "damaged-%s-%s-%s-%s" % (name, how, command, ranks))
                            damage(os.path.join(out, name))
                            before = ir.tree_hashes(out)
                            args = [command, SCENE, "-o", out, "--restart", "latest"]
                            if command == "run":
                                args.append("--quiet")
                            line = self.refused(args, ranks)
                            self.assertIn(os.path.join(out, name), line)
                            self.assertIn("nothing was changed", line)
                            self.assertEqual(ir.tree_hashes(out), before)
                            shutil.rmtree(out)


if __name__ == "__main__":
    unittest.main()
