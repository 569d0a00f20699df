#!/usr/bin/python3
"""src/layering.cmake: the include-direction check passes on the tree and fails, naming the file
and the rule, on a copy of the tree with one wrong-way include added."""
import os
import shutil
import subprocess
import tempfile
import unittest

from icepd_run import SOURCE_DIR


def check(root):
    return subprocess.run(["cmake", "-DROOT=" + root, "-P",
                           os.path.join(root, "src", "layering.cmake")],
                          capture_output=True, text=True, timeout=60)


class Layering(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.root = self.tmp.name
        for d in ("src", "include"):
            shutil.copytree(os.path.join(SOURCE_DIR, d), os.path.join(self.root, d))

    def tearDown(self):
        self.tmp.cleanup()

    def test_tree_as_committed_passes(self):
        proc = check(self.root)
        self.assertEqual(proc.returncode, 0, proc.stdout + proc.stderr)
        self.assertIn("layering ok", proc.stdout + proc.stderr)

    def add_include(self, relpath, header):
        path = os.path.join(self.root, relpath)
        with open(path) as f:
            text = f.read()
        with open(path, "w") as f:
            f.write('#include "%s"\n' % header + text)

    def test_lower_layer_including_a_higher_one_fails(self):
        self.add_include("src/scene/scene.cpp", "icepd/run/solver.hpp")
        proc = check(self.root)
        self.assertNotEqual(proc.returncode, 0)
        out = proc.stdout + proc.stderr
        self.assertIn("scene.cpp", out)
        self.assertIn("'scene' may include only: scene, core", out)

    def test_sideways_include_fails(self):
        # io and models sit side by side: neither may use the other.
        self.add_include("include/icepd/io/hdf5.hpp", "icepd/models/forces.hpp")
        proc = check(self.root)
        self.assertNotEqual(proc.returncode, 0)
        self.assertIn("reaches up or across to 'models'", proc.stdout + proc.stderr)

    def test_include_without_a_folder_fails(self):
        self.add_include("src/models/pmb.cpp", "icepd/pmb.hpp")
        proc = check(self.root)
        self.assertNotEqual(proc.returncode, 0)
        self.assertIn("names no folder", proc.stdout + proc.stderr)


if __name__ == "__main__":
    unittest.main()
