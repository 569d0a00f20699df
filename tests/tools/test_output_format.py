#!/usr/bin/python3
"""The files a run writes, as docs/output-format.md describes them: a units attribute on every
dataset (and in the XDMF), an integer step, chunked + compressed per-point datasets, the
current position per snapshot as the XDMF geometry, a t = 0 snapshot, and every dataset
named in the document. Read through icepd_py.open_run, the reader the tools use."""
import os
import re
import sys
import unittest
import xml.etree.ElementTree as ET

import numpy as np
import h5py

import icepd_run as ir
import icepd_testlib as lib

sys.path.insert(0, ir.TOOLS)
import icepd_py  # noqa: E402

DOC = os.path.join(ir.SOURCE_DIR, "docs", "output-format.md")


def datasets(path):
    out = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda n, o: out.__setitem__(n, o) if isinstance(o, h5py.Dataset) else None)
        return {n: (o.shape, o.dtype, o.attrs.get("units"), o.compression, o.shuffle, o.chunks)
                for n, o in out.items()}


def doc_name(path):
    """A dataset's path as the document spells it: step_NNNNNNNN, force/B."""
    path = re.sub(r"step_\d{8}", "step_NNNNNNNN", path)
    return re.sub(r"^(force|pile_position)/.*$", r"\1/B", path)


@unittest.skipUnless(os.access(ir.BIN, os.X_OK), "needs the icepd binary (ICEPD_BIN)")
class OutputFormat(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = ir.tempdir()
        d = cls.tmp.__enter__()
        scene = os.path.join(d, "tiny.yaml")
        with open(scene, "w") as f:
            f.write(lib.REAL_SCENE)
        cls.out = os.path.join(d, "out")
        ir.run(scene, cls.out, ranks=2, args=[
            "--set", "time.steps=200", "--set", "output={fields_every: 100, history_every: "
            "10, fields: [displacement, velocity, damage, body]}"])
        cls.history = datasets(os.path.join(cls.out, "history.h5"))
        cls.fields = datasets(os.path.join(cls.out, "fields.h5"))

    @classmethod
    def tearDownClass(cls):
        cls.tmp.__exit__(None, None, None)

    def test_every_dataset_has_units(self):
        for name, (shape, dtype, units, *_) in {**self.history, **self.fields}.items():
            self.assertIsNotNone(units, name)
            self.assertTrue(str(units), name)
        self.assertEqual(self.history["time"][2], "s")
        self.assertEqual(self.history["force/pile"][2], "N")
        self.assertEqual(self.history["pile_position/pile"][2], "m")
        self.assertEqual(self.history["kinetic_energy"][2], "J")
        self.assertEqual(self.history["energy_balance_error"][2], "1")  # relative, not J
        self.assertEqual(self.fields["step_00000100/velocity"][2], "m/s")
        self.assertEqual(self.fields["position"][2], "m")

    def test_step_is_an_integer(self):
        shape, dtype = self.history["step"][:2]
        self.assertEqual(dtype, np.int64)
        with h5py.File(os.path.join(self.out, "history.h5"), "r") as f:
            np.testing.assert_array_equal(f["step"][...], np.arange(0, 201, 10))

    def test_per_point_datasets_are_chunked_and_compressed(self):
        for name, (shape, dtype, units, comp, shuffle, chunks) in self.fields.items():
            self.assertEqual(comp, "gzip", name)
            self.assertTrue(shuffle, name)
            self.assertEqual(chunks[0], min(shape[0], 32768), name)

    def test_t0_snapshot_and_current_position(self):
        run = icepd_py.open_run(self.out)
        self.assertEqual(run.steps, [0, 100, 200])
        self.assertEqual(run.snapshot(0).time, 0.0)
        np.testing.assert_array_equal(run.field(0, "displacement"), 0.0)
        np.testing.assert_array_equal(run.field(0, "damage"), 0.0)
        for step in run.steps:
            np.testing.assert_array_equal(run.field(step, "current_position"),
                                          run.reference_position + run.field(step, "displacement"))
        np.testing.assert_array_equal(run.current_position(200),
                                      run.field(200, "current_position"))
        self.assertGreater(np.abs(run.field(200, "displacement")).max(), 1e-4)
        self.assertEqual(run.body_names, ["ice", "pile"])
        self.assertEqual(run.rigid_body_ids(), [1])
        self.assertEqual(run.history_units["force/pile"], "N")
        self.assertEqual(run.scene["name"], "ice-cylinder-tiny")
        self.assertEqual(run.field_units(100, "damage"), "1")

    def test_xdmf_geometry_is_the_current_position_with_units(self):
        root = ET.parse(os.path.join(self.out, "fields.xdmf")).getroot()
        grids = root.findall("./Domain/Grid/Grid")
        self.assertEqual([g.get("Name") for g in grids],
                         ["step_00000000", "step_00000100", "step_00000200"])
        for g in grids:
            geo = g.find("Geometry")
            self.assertTrue(geo.find("DataItem").text.endswith(
                "/%s/current_position" % g.get("Name")))
            self.assertEqual(geo.find("Information").get("Value"), "m")
            attrs = {a.get("Name"): a for a in g.findall("Attribute")}
            for name, unit in (("body", "1"), ("reference_position", "m"),
                               ("displacement", "m"), ("velocity", "m/s"), ("damage", "1")):
                info = attrs[name].find("Information")
                self.assertEqual((info.get("Name"), info.get("Value")), ("units", unit), name)

    def test_the_document_names_every_dataset(self):
        with open(DOC) as f:
            doc = f.read()
        listed = [("`%s`" % doc_name(n), v) for n, v in self.history.items()] + \
                 [("`/%s`" % doc_name(n), v) for n, v in self.fields.items()]
        for name, (shape, dtype, units, *_) in listed:
            row = [ln for ln in doc.splitlines() if ln.startswith("| " + name + " |")]
            self.assertEqual(len(row), 1, name)
            self.assertIn("| %s |" % units, row[0], name)
            self.assertIn("| %s |" % dtype, row[0], name)
        self.assertFalse("MEASUREMENTS" in doc, "the measurements are missing")


if __name__ == "__main__":
    unittest.main()
