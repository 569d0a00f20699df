"""Hostile command lines and directories (docs/reliability.md, "Bad input"): an `-options_file`
that does not exist, is a directory or cannot be read is one input error before PETSc starts;
command-line errors are printed once per job; a read-only output directory (run as an
unprivileged user: root writes anywhere) is one line and stays byte-identical. Each on 1 and 2
ranks."""
import os
import shutil
import subprocess
import tempfile
import unittest

import icepd_run as ir

SCENE = ir.scene_path("tests", "reliability", "scenes", "pmb-pull.yaml")  # 300 steps, ckpt 50
SHORT = ["--set", "time.steps=60"]
CASE_TIMEOUT = 120
NOBODY = 65534


def as_nobody():
    """The argv prefix that runs a command as an unprivileged user, or (None, why not)."""
    if os.geteuid() != 0:
        return [], None  # already unprivileged
    setpriv = shutil.which("setpriv")
    if setpriv is None:
        return None, "setpriv (util-linux) is not installed"
    prefix = [setpriv, "--reuid=%d" % NOBODY, "--regid=%d" % NOBODY, "--clear-groups", "--"]
    r = subprocess.run(prefix + ["true"], capture_output=True, text=True)
    if r.returncode != 0:
        return None, "cannot switch to uid %d here: %s" % (NOBODY, r.stderr.strip())
    r = subprocess.run(prefix + [ir.BIN, "--version"], capture_output=True, text=True)
    if r.returncode != 0:
        return None, "uid %d cannot run %s: %s" % (NOBODY, ir.BIN, r.stderr.strip())
    return prefix, None


class OneLineMixin:
    def one_line(self, r, rc):
        text = r.stdout + r.stderr
        self.assertEqual(r.returncode, rc, text)
        lines = ir.error_lines(text)
        self.assertEqual(len(lines), 1, text)
        for noise in ("PETSC ERROR", "MPI_ABORT", "HDF5-DIAG"):
            self.assertNotIn(noise, text)
        return lines[0]


class OptionsFileTest(OneLineMixin, unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="icepd-options-")

    def tearDown(self):
        shutil.rmtree(self.tmp, ignore_errors=True)

    def test_missing_or_directory_options_file_is_one_input_error(self):
        missing = os.path.join(self.tmp, "no-such.opts")
        cases = ((missing, "No such file or directory"), (self.tmp, "is a directory"))
        for path, why in cases:
            for command in ("run", "check"):
                for ranks in (None, 2):
                    with self.subTest(path=path, command=command, ranks=ranks):
                        out = os.path.join(self.tmp, "out")
                        r = ir.icepd([command, SCENE, "-o", out, "--quiet", *SHORT,
                                      "-options_file", path], ranks=ranks, timeout=CASE_TIMEOUT)
                        line = self.one_line(r, 2)
                        self.assertIn("-options_file '%s'" % path, line)
                        self.assertIn(why, line)
                        self.assertFalse(os.path.exists(out), "output directory created")

    def test_options_file_in_petsc_options_is_checked_too(self):
        missing = os.path.join(self.tmp, "env.opts")
        for ranks in (None, 2):
            with self.subTest(ranks=ranks):
                r = ir.icepd(["check", SCENE, *SHORT], ranks=ranks, timeout=CASE_TIMEOUT,
                             env={"PETSC_OPTIONS": "-options_file " + missing})
                self.assertIn(missing, self.one_line(r, 2))

    def test_an_existing_options_file_is_read(self):
        opts = os.path.join(self.tmp, "good.opts")
        with open(opts, "w") as f:
            f.write("-ts_max_steps 7\n")
        out = os.path.join(self.tmp, "good")
        r = ir.icepd(["run", SCENE, "-o", out, "--quiet", "-options_file", opts], ranks=2,
                     timeout=CASE_TIMEOUT)
        self.assertEqual(r.returncode, 0, r.stdout + r.stderr)
        self.assertIn("done: 7 steps", r.stdout)

    def test_command_line_errors_are_printed_once_on_two_ranks(self):
        cases = ((["run", SCENE, "--restart"], "--restart expects"),
                 (["run", SCENE, "-o"], "-o expects"),
                 (["run", SCENE, "--restart", "latest", "--overwrite"], "give one of them"),
                 (["check", SCENE, "--max-memory"], "--max-memory expects"),
                 (["run", SCENE, "extra.yaml"], "unexpected argument 'extra.yaml'"))
        for args, text in cases:
            with self.subTest(args=args):
                r = ir.icepd(args, ranks=2, timeout=CASE_TIMEOUT)
                self.assertIn(text, self.one_line(r, 2))


class ReadOnlyDirectoryTest(OneLineMixin, unittest.TestCase):
    """As uid 65534 (nobody): root is never refused a write, so the case needs another user."""

    @classmethod
    def setUpClass(cls):
        cls.prefix, why = as_nobody()
        if cls.prefix is None:
            raise unittest.SkipTest(why)
        cls.tmp = tempfile.mkdtemp(prefix="icepd-readonly-")
        os.chmod(cls.tmp, 0o755)
        cls.ref = os.path.join(cls.tmp, "reference")
        os.mkdir(cls.ref)
        cls.own(cls.ref)
        r = cls.run_as_nobody(["run", SCENE, "-o", cls.ref, "--quiet", *SHORT], ranks=2)
        if r.returncode != 0:
            raise RuntimeError("reference run as nobody failed:\n" + r.stdout + r.stderr)

    @classmethod
    def tearDownClass(cls):
        if getattr(cls, "tmp", None):
            for root, dirs, _ in os.walk(cls.tmp):
                for d in dirs:
                    os.chmod(os.path.join(root, d), 0o755)
            shutil.rmtree(cls.tmp, ignore_errors=True)

    @classmethod
    def own(cls, path):
        if os.geteuid() == 0:
            os.chown(path, NOBODY, NOBODY)

    @classmethod
    def run_as_nobody(cls, args, ranks):
        env = ir.environment()
        env["HOME"] = cls.tmp  # nobody's home does not exist; Open MPI and PETSc look there
        return subprocess.run(cls.prefix + ir.command(args, ranks), capture_output=True,
                              text=True, env=env, timeout=CASE_TIMEOUT, cwd=cls.tmp)

    def read_only_copy(self, name):
        out = os.path.join(self.tmp, name)
        shutil.copytree(self.ref, out)
        for root, dirs, files in os.walk(out):
            for f in files:
                self.own(os.path.join(root, f))
        self.own(out)
        os.chmod(out, 0o555)
        return out

    def test_read_only_output_directory_is_one_line_and_unchanged(self):
        for ranks in (None, 2):
            with self.subTest(ranks=ranks, case="new run into an empty read-only directory"):
                empty = os.path.join(self.tmp, "empty-%s" % ranks)
                os.mkdir(empty)
                self.own(empty)
                os.chmod(empty, 0o555)
                r = self.run_as_nobody(["run", SCENE, "-o", empty, "--quiet", *SHORT], ranks)
                line = self.one_line(r, 2)
                self.assertIn(empty, line)
                self.assertIn("Permission denied", line)
                self.assertEqual(os.listdir(empty), [])
            for case, extra in (("restart", ["--restart", "latest"]),
                                ("overwrite", ["--overwrite"])):
                with self.subTest(ranks=ranks, case=case):
                    out = self.read_only_copy("%s-%s" % (case, ranks))
                    before = ir.tree_hashes(out)
                    r = self.run_as_nobody(["run", SCENE, "-o", out, "--quiet", *SHORT, *extra],
                                           ranks)
                    line = self.one_line(r, 2)
                    self.assertIn(out, line)
                    self.assertIn("Permission denied", line)
                    self.assertEqual(ir.tree_hashes(out), before)

    def test_unreadable_options_file_is_one_input_error(self):
        opts = os.path.join(self.tmp, "secret.opts")
        with open(opts, "w") as f:
            f.write("-ts_max_steps 3\n")
        os.chmod(opts, 0o000)
        for ranks in (None, 2):
            with self.subTest(ranks=ranks):
                r = self.run_as_nobody(["check", SCENE, *SHORT, "-options_file", opts], ranks)
                line = self.one_line(r, 2)
                self.assertIn("-options_file '%s': cannot be read: Permission denied" % opts, line)


if __name__ == "__main__":
    unittest.main()
