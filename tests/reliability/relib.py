"""Helpers for the reliability tests: run icepd (optionally under mpirun) in its own process
group, wait for a marker on stderr, kill it, hash directories, compare outputs."""
import hashlib
import os
import shlex
import signal
import subprocess
import threading
import time

BIN = os.environ.get("ICEPD_BIN", "icepd")
MPIEXEC = os.environ.get("ICEPD_MPIEXEC", "mpirun")
SOURCE = os.environ.get("ICEPD_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", ".."))
SCENES = os.path.join(SOURCE, "tests", "reliability", "scenes")
TIMEOUT = 300  # generous: the shared 2-core box can be heavily loaded


def command(args, ranks=None):
    """icepd argv; ranks=None runs the binary directly (MPI singleton)."""
    if ranks is None:
        return [BIN] + list(args)
    return [MPIEXEC, "--oversubscribe", "-n", str(ranks), BIN] + list(args)


def run(args, ranks=None, env=None, timeout=TIMEOUT):
    full_env = dict(os.environ)
    full_env.update(env or {})
    return subprocess.run(command(args, ranks), capture_output=True, text=True, env=full_env,
                          timeout=timeout)


class Background:
    """A run in its own session; stderr/stdout collected by threads so markers can be awaited."""

    def __init__(self, args, ranks=None, env=None, argv=None):
        """argv, if given, is run as is (e.g. a job script) instead of icepd ARGS."""
        full_env = dict(os.environ)
        full_env.update(env or {})
        self.proc = subprocess.Popen(argv or command(args, ranks), stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True, env=full_env,
                                     start_new_session=True)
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


def quoted(argv):
    return " ".join(shlex.quote(a) for a in argv)
