"""Run the icepd binary from script tests: locate it and the MPI launcher from the environment
ctest sets (ICEPD_BIN, ICEPD_MPIEXEC, ICEPD_SOURCE_DIR), run a scene on N ranks, read outputs."""

import os
import subprocess
import tempfile

import h5py
import numpy as np

SOURCE_DIR = os.environ.get("ICEPD_SOURCE_DIR") or os.path.abspath(
    os.path.join(os.path.dirname(__file__), "..", ".."))
BIN = os.environ.get("ICEPD_BIN") or os.path.join(SOURCE_DIR, "build", "icepd")
MPIEXEC = os.environ.get("ICEPD_MPIEXEC") or "mpirun"

MPI_ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
               OMPI_MCA_rmaps_base_oversubscribe="1")


def scene_path(*parts):
    return os.path.join(SOURCE_DIR, *parts)


def run(scene, out_dir, ranks=1, args=(), check=True, timeout=600):
    """icepd run SCENE -o OUT_DIR on `ranks` MPI ranks; returns the CompletedProcess."""
    cmd = [MPIEXEC, "--oversubscribe", "-n", str(ranks), BIN, "run", scene, "-o", out_dir,
           "--quiet", *args]
    proc = subprocess.run(cmd, env=MPI_ENV, capture_output=True, text=True, timeout=timeout)
    if check and proc.returncode != 0:
        raise AssertionError("icepd failed (%d): %s\nstdout:\n%s\nstderr:\n%s" %
                             (proc.returncode, " ".join(cmd), proc.stdout, proc.stderr))
    return proc


def last_snapshot(out_dir):
    """Dict of the last field snapshot's arrays (scene-id order) plus 'step' and 'time'."""
    with h5py.File(os.path.join(out_dir, "fields.h5"), "r") as f:
        steps = sorted(k for k in f.keys() if k.startswith("step_"))
        g = f[steps[-1]]
        data = {k: np.array(g[k]) for k in g.keys()}
        data["step"] = int(g.attrs["step"])
        data["time"] = float(g.attrs["time"])
        data["position"] = np.array(f["position"])
    return data


def history(out_dir):
    with h5py.File(os.path.join(out_dir, "history.h5"), "r") as f:
        out = {}
        f.visititems(lambda name, obj: out.__setitem__(name, np.array(obj))
                     if isinstance(obj, h5py.Dataset) else None)
    return out


def tempdir(prefix="icepd-test-"):
    return tempfile.TemporaryDirectory(prefix=prefix)
