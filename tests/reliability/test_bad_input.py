"""Bad input at the CLI: every malformed scene of tests/scenes/bad, a missing scene file, an
output directory holding another run, and an unusable output path each make `icepd run` exit
non-zero with a one-line error, and leave an existing output directory byte-for-byte untouched."""
import concurrent.futures
import glob
import os
import shutil
import tempfile
import unittest

import icepd_run as ir

BAD = ir.scene_path("tests", "scenes", "bad")
GOOD = ir.scene_path("tests", "reliability", "scenes", "pmb-pull.yaml")


def error_lines(result):
    """Non-empty stderr lines (the error must be exactly one)."""
    return [l for l in result.stderr.splitlines() if l.strip()]


class BadInputTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="icepd-bad-")
        cls.previous = os.path.join(cls.tmp, "previous")
        r = ir.icepd(["run", GOOD, "-o", cls.previous, "--quiet", "--set", "time.steps=20"])
        if r.returncode != 0:
            raise RuntimeError("valid run failed:\n" + r.stdout + r.stderr)
        cls.previous_hashes = ir.tree_hashes(cls.previous)

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def assert_untouched(self):
        self.assertEqual(ir.tree_hashes(self.previous), self.previous_hashes,
                         "a failed run changed the existing output directory")

    def test_every_corpus_file_fails_with_its_message_and_touches_nothing(self):
        files = sorted(glob.glob(os.path.join(BAD, "*.yaml")))
        self.assertGreaterEqual(len(files), 100)

        def one(path):
            with open(path, encoding="utf-8", errors="replace") as f:
                first = f.readline().rstrip("\n")
            return path, first, ir.icepd(["run", path, "-o", self.previous], timeout=120)

        with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool:
            results = list(pool.map(one, files))
        for path, first, r in results:
            with self.subTest(scene=os.path.basename(path)):
                self.assertTrue(first.startswith("# expect: "), first)
                expect = first[len("# expect: "):]
                self.assertNotEqual(r.returncode, 0)
                lines = error_lines(r)
                self.assertEqual(len(lines), 1, r.stderr)
                line = lines[0]
                self.assertTrue(line.startswith("icepd: error: " + path), line)
                self.assertIn(expect, line)
                self.assertNotIn("Traceback", r.stdout + r.stderr)
                # A located error names the line and, past the top level, the key.
                if ": key '" in line:
                    self.assertRegex(line, r"^icepd: error: [^:]+:\d+: key '[^']+': ")
        self.assert_untouched()

    def test_missing_scene_file(self):
        missing = os.path.join(self.tmp, "no-such-scene.yaml")
        r = ir.icepd(["run", missing, "-o", self.previous])
        self.assertNotEqual(r.returncode, 0)
        lines = error_lines(r)
        self.assertEqual(len(lines), 1, r.stderr)
        self.assertIn(missing, lines[0])
        self.assertIn("cannot open the scene file", lines[0])
        self.assert_untouched()

    def test_directory_with_another_run_is_refused_without_overwrite(self):
        # A valid but different scene (another step count) into the directory of a previous run.
        r = ir.icepd(["run", GOOD, "-o", self.previous, "--set", "time.steps=30", "--quiet"])
        self.assertNotEqual(r.returncode, 0)
        lines = error_lines(r)
        self.assertEqual(len(lines), 1, r.stderr)
        self.assertIn("already holds a run", lines[0])
        self.assertIn("--overwrite", lines[0])
        self.assert_untouched()

    def test_output_path_that_cannot_be_a_directory(self):
        a_file = os.path.join(self.tmp, "plain-file")
        with open(a_file, "w") as f:
            f.write("not a directory\n")
        for out in (os.path.join(a_file, "out"), a_file, "/proc/icepd-cannot-create-here"):
            with self.subTest(out=out):
                r = ir.icepd(["run", GOOD, "-o", out, "--quiet", "--set", "time.steps=5"])
                self.assertNotEqual(r.returncode, 0)
                lines = error_lines(r)
                self.assertEqual(len(lines), 1, r.stderr)
                self.assertIn("cannot create output directory", lines[0])
        with open(a_file) as f:
            self.assertEqual(f.read(), "not a directory\n")

    @unittest.skipIf(os.geteuid() == 0, "root ignores directory permissions")
    def test_read_only_parent_directory(self):
        parent = os.path.join(self.tmp, "read-only")
        os.mkdir(parent, 0o555)
        try:
            r = ir.icepd(["run", GOOD, "-o", os.path.join(parent, "out"), "--quiet"])
            self.assertNotEqual(r.returncode, 0)
            self.assertEqual(len(error_lines(r)), 1, r.stderr)
            self.assertIn("cannot create output directory", r.stderr)
        finally:
            os.chmod(parent, 0o755)

    def test_restart_errors_touch_nothing(self):
        for args, text in (
            (["--restart", "latest", "-o", self.tmp], "no checkpoint"),
            (["--restart", os.path.join(self.tmp, "nope.h5"), "-o", self.previous],
             "no such checkpoint file"),
            (["--restart", GOOD, "-o", self.previous], "not an HDF5 file"),
        ):
            with self.subTest(args=args):
                r = ir.icepd(["run", GOOD, "--quiet"] + args)
                self.assertNotEqual(r.returncode, 0)
                lines = error_lines(r)
                self.assertEqual(len(lines), 1, r.stderr)
                self.assertIn(text, lines[0])
        self.assert_untouched()


if __name__ == "__main__":
    unittest.main()
