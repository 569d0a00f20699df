"""The one launcher of the script tests: locate the icepd binary, the MPI launcher and the
source tree from the environment ctest sets (ICEPD_BIN, ICEPD_MPIEXEC, ICEPD_SOURCE_DIR; each
falls back to the checkout this file is in), run icepd or a tool (in the foreground, or in the
background in its own session so markers can be awaited and the whole job killed), and read
the outputs (history.h5, fields.h5, scene.json, directory hashes).

tests/CMakeLists.txt puts tests/support on PYTHONPATH; test-specific fakes (the fake solver of
tests/tools/icepd_testlib.py) stay beside their tests."""

import hashlib
import json
import os
import shlex
import shutil
import signal
import subprocess
import tempfile
import threading
import time
import unittest

import h5py
import numpy as np

SOURCE_DIR = os.environ.get("ICEPD_SOURCE_DIR") or os.path.abspath(
    os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
BIN = os.environ.get("ICEPD_BIN") or os.path.join(SOURCE_DIR, "build", "icepd")
MPIEXEC = os.environ.get("ICEPD_MPIEXEC") or "mpirun"
TOOLS = os.path.join(SOURCE_DIR, "tools")
JOBS = os.path.join(SOURCE_DIR, "jobs")
PY = "/usr/bin/python3"  # Debian's, with numpy/scipy/h5py/matplotlib (not a pyenv shim)
TIMEOUT = 300  # generous: the shared 2-core box can be heavily loaded


def environment(**extra):
    """os.environ plus what Open MPI needs to run as root and oversubscribed, no .pyc files
    written into the checkout, and `extra` (NAME=value, replacing what is set)."""
    e = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    for key in ("OMPI_ALLOW_RUN_AS_ROOT", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM",
                "OMPI_MCA_rmaps_base_oversubscribe"):
        e.setdefault(key, "1")
    e.update({k: str(v) for k, v in extra.items()})
    return e


MPI_ENV = environment()


def launcher():
    """The MPI launcher from the test environment when it is installed, else 'mpirun' if that
    is, else 'none' (tools that take ICEPD_MPIEXEC then run the solver directly)."""
    if shutil.which(MPIEXEC.split()[0]):
        return MPIEXEC
    return "mpirun" if shutil.which("mpirun") else "none"


def scene_path(*parts):
    return os.path.join(SOURCE_DIR, *parts)


def command(args, ranks=None):
    """icepd argv; ranks=None runs the binary directly (MPI singleton)."""
    if ranks is None:
        return [BIN] + list(args)
    return MPIEXEC.split() + ["--oversubscribe", "-n", str(ranks), BIN] + list(args)


def icepd(args, ranks=None, env=None, timeout=TIMEOUT):
    """icepd ARGS (see command) with `env` (dict) added to the environment; returns the
    CompletedProcess (text)."""
    return subprocess.run(command(args, ranks), capture_output=True, text=True,
                          env=environment(**(env or {})), timeout=timeout)


def run(scene, out_dir, ranks=1, args=(), check=True, timeout=600):
    """icepd run SCENE -o OUT_DIR --quiet on `ranks` MPI ranks; raises on failure if check."""
    cmd = command(["run", scene, "-o", out_dir, "--quiet", *args], ranks)
    proc = subprocess.run(cmd, env=MPI_ENV, capture_output=True, text=True, timeout=timeout)
    if check and proc.returncode != 0:
        raise AssertionError("icepd failed (%d): %s\nstdout:\n%s\nstderr:\n%s" %
                             (proc.returncode, " ".join(cmd), proc.stdout, proc.stderr))
    return proc


def tool(path, *args, timeout=600, env=None):
    """A Python tool or job script (tools/..., jobs/...) run with Debian's interpreter and `env`
    (dict) added to the environment; returns the CompletedProcess (text)."""
    return subprocess.run([PY, path] + [str(a) for a in args], capture_output=True, text=True,
                          env=environment(**(env or {})), timeout=timeout)


class Background:
    """A run in its own session; stderr/stdout collected by threads so markers can be awaited."""

    def __init__(self, args, ranks=None, env=None, argv=None):
        """argv, if given, is run as is (e.g. a job script) instead of icepd ARGS; env (dict)
        is added to the environment."""
        self.proc = subprocess.Popen(argv or command(args, ranks), stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True,
                                     env=environment(**(env or {})), start_new_session=True)
        self.out, self.err = [], []
        self._threads = [threading.Thread(target=self._pump, args=(self.proc.stdout, self.out)),
                         threading.Thread(target=self._pump, args=(self.proc.stderr, self.err))]
        for t in self._threads:
            t.daemon = True
            t.start()

    @staticmethod
    def _pump(stream, sink):
        for line in stream:
            sink.append(line)

    def wait_for(self, marker, timeout=TIMEOUT):
        end = time.time() + timeout
        while time.time() < end:
            if any(marker in line for line in self.err + self.out):
                return True
            if self.proc.poll() is not None:
                time.sleep(0.2)  # let the pumps drain
                return any(marker in line for line in self.err + self.out)
            time.sleep(0.05)
        return False

    def signal(self, sig):
        os.kill(self.proc.pid, sig)

    def session_pids(self):
        """Every live process of the job's session (mpirun puts ranks in their own groups)."""
        pids = []
        for entry in os.listdir("/proc"):
            if entry.isdigit():
                try:
                    if os.getsid(int(entry)) == self.proc.pid:
                        pids.append(int(entry))
                except OSError:
                    pass
        return pids

    def kill_group(self):
        """SIGKILL every process of the session and wait until they are gone."""
        end = time.time() + 60
        while time.time() < end:
            pids = self.session_pids()
            if not pids:
                break
            for pid in pids:
                try:
                    os.kill(pid, signal.SIGKILL)
                except OSError:
                    pass
            if self.proc.poll() is None:
                try:
                    self.proc.wait(timeout=1)
                except subprocess.TimeoutExpired:
                    pass
            time.sleep(0.05)
        self.proc.wait(timeout=60)

    def wait(self, timeout=TIMEOUT):
        try:
            rc = self.proc.wait(timeout=timeout)
        finally:
            if self.proc.poll() is None:
                self.kill_group()
        for t in self._threads:
            t.join(timeout=10)
        return rc

    def text(self):
        return "".join(self.out) + "".join(self.err)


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


def run_scene(out_dir):
    """The resolved scene a run wrote (OUT_DIR/scene.json)."""
    with open(os.path.join(out_dir, "scene.json"), encoding="utf-8") as f:
        return json.load(f)


def tree_hashes(path):
    """{relative path: sha256} of every file below path (plus the directory listing itself)."""
    out = {}
    for root, dirs, files in os.walk(path):
        dirs.sort()
        for name in sorted(files):
            full = os.path.join(root, name)
            with open(full, "rb") as f:
                out[os.path.relpath(full, path)] = hashlib.sha256(f.read()).hexdigest()
        for name in dirs:
            out[os.path.relpath(os.path.join(root, name), path) + "/"] = "dir"
    return out


def read_text(path):
    with open(path) as f:
        return f.read()


def quoted(argv):
    return " ".join(shlex.quote(a) for a in argv)


def error_lines(text):
    """The `icepd: error` lines of a run's output (a failing run must print exactly one)."""
    return [l for l in text.splitlines() if "icepd: error" in l]


def tempdir(prefix="icepd-test-"):
    return tempfile.TemporaryDirectory(prefix=prefix)


class ReferenceRunTest(unittest.TestCase):
    """A test class whose tests start from one finished run: SCENE is run once on 2 ranks into
    `cls.ref` (under a temporary `cls.tmp`, prefix PREFIX) before the tests, and each test
    takes its own copy with copy_of_reference(name)."""
    SCENE = None
    PREFIX = "icepd-test-"

    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix=cls.PREFIX)
        cls.ref = os.path.join(cls.tmp, "reference")
        r = icepd(["run", cls.SCENE, "-o", cls.ref, "--quiet"], ranks=2, timeout=600)
        if r.returncode != 0:
            raise RuntimeError("reference run failed:\n" + r.stdout + r.stderr)

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def copy_of_reference(self, name):
        out = os.path.join(self.tmp, name)
        shutil.copytree(self.ref, out)
        return out
