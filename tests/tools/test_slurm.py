#!/usr/bin/python3
"""Real Slurm: a throw-away single-node cluster on localhost (own slurm.conf and MUNGE key in a
temporary directory) runs the 2-case sweep through jobs/slurm/submit-sweep with the fake
solver (and the real one if ICEPD_REAL_SOLVER=1). Skipped, with the reason, only when the
daemons are not installed (tools/setup-slurm installs them) or cannot start here."""
import atexit
import csv
import os
import shutil
import signal
import socket
import subprocess
import tempfile
import sys
import time
import unittest

import icepd_run as ir
import icepd_testlib as lib

START_TIMEOUT = 60     # s for munged + slurmctld + slurmd to come up
JOB_TIMEOUT = 180      # s for the sweep and its summary


def find(prog):
    return shutil.which(prog) or next((p for p in ("/usr/sbin/" + prog, "/usr/bin/" + prog)
                                       if os.access(p, os.X_OK)), None)


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Cluster:
    """munged + slurmctld + slurmd on localhost; every process is stopped by stop()."""

    def __init__(self, root):
        self.root = root
        self.procs = []
        self.env = None

    def log(self, name):
        p = os.path.join(self.root, name)
        return ir.read_text(p)[-3000:] if os.path.exists(p) else "(no %s)" % name

    def start(self):
        r = self.root
        for d in ("munge", "state", "spool"):
            os.makedirs(os.path.join(r, d), mode=0o700)
        os.chmod(r, 0o755)
        key = os.path.join(r, "munge", "munge.key")
        self.sock = os.path.join(r, "munge", "munge.socket")
        if find("mungekey"):
            subprocess.run([find("mungekey"), "-c", "-k", key], check=True, timeout=30,
                           capture_output=True)
        else:
            with open(key, "wb") as f:
                f.write(os.urandom(1024))
        os.chmod(key, 0o600)
        self.spawn("munged", [find("munged"), "-F", "--force", "--key-file", key,
                              "--socket", self.sock,
                              "--pid-file", os.path.join(r, "munge", "munged.pid"),
                              "--log-file", os.path.join(r, "munge", "munged.log"),
                              "--seed-file", os.path.join(r, "munge", "munged.seed")])
        self.wait_for(lambda: os.path.exists(self.sock), "munged socket", "munge/munged.log")
        conf = os.path.join(r, "slurm.conf")
        user = "root" if os.geteuid() == 0 else os.environ.get("USER", "root")
        with open(conf, "w") as f:
            f.write("\n".join([
                "ClusterName=icepdtest", "SlurmctldHost=localhost",
                "SlurmctldPort=%d" % free_port(), "SlurmdPort=%d" % free_port(),
                "AuthType=auth/munge", "CredType=cred/munge",
                "AuthInfo=socket=%s" % self.sock,
                "SlurmUser=%s" % user, "SlurmdUser=%s" % user,
                "StateSaveLocation=%s/state" % r, "SlurmdSpoolDir=%s/spool" % r,
                "SlurmctldPidFile=%s/slurmctld.pid" % r, "SlurmdPidFile=%s/slurmd.pid" % r,
                "SlurmctldLogFile=%s/slurmctld.log" % r, "SlurmdLogFile=%s/slurmd.log" % r,
                "ProctrackType=proctrack/linuxproc", "TaskPlugin=task/none",
                "SelectType=select/cons_tres", "SelectTypeParameters=CR_CPU",
                "SchedulerType=sched/backfill", "MpiDefault=none", "ReturnToService=2",
                "JobAcctGatherType=jobacct_gather/none",
                "AccountingStorageType=accounting_storage/none",
                "SlurmctldTimeout=30", "SlurmdTimeout=30", "InactiveLimit=0", "MinJobAge=300",
                "SlurmctldDebug=info", "SlurmdDebug=info",
                "NodeName=localhost NodeAddr=127.0.0.1 CPUs=2 RealMemory=1000 State=UNKNOWN",
                "PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP",
                ""]))
        self.env = ir.environment(SLURM_CONF=conf)
        for k in list(self.env):
            if k.startswith(("SLURM_", "SBATCH_", "SRUN_")) and k != "SLURM_CONF":
                del self.env[k]
        self.spawn("slurmctld", [find("slurmctld"), "-D", "-i", "-f", conf])
        self.spawn("slurmd", [find("slurmd"), "-D", "-N", "localhost", "-f", conf])
        sinfo = find("sinfo")

        def idle():
            p = subprocess.run([sinfo, "-h", "-o", "%t"], env=self.env, capture_output=True,
                               text=True, timeout=10)
            return p.returncode == 0 and p.stdout.strip() in ("idle", "mix", "alloc")
        self.wait_for(idle, "node localhost idle", "slurmctld.log")

    def spawn(self, name, cmd):
        out = open(os.path.join(self.root, name + ".stdout"), "w")
        p = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, env=self.env,
                             start_new_session=True)
        out.close()
        self.procs.append((name, p))

    def wait_for(self, pred, what, logname):
        deadline = time.time() + START_TIMEOUT
        while time.time() < deadline:
            for name, p in self.procs:
                if p.poll() is not None:
                    raise RuntimeError("%s exited (%s) while waiting for %s:\n%s\n%s" % (
                        name, p.returncode, what, ir.read_text(
                            os.path.join(self.root, name + ".stdout"))[-2000:], self.log(logname)))
            try:
                if pred():
                    return
            except (OSError, subprocess.TimeoutExpired):
                pass
            time.sleep(0.5)
        raise RuntimeError("timed out after %d s waiting for %s:\n%s"
                           % (START_TIMEOUT, what, self.log(logname)))

    def stop(self):
        # cancel our cluster's jobs (bounded), then stop slurmd, slurmctld, munged in reverse
        # order: SIGTERM to each daemon's process group, SIGKILL after 10 s
        if self.env and any(n == "slurmctld" and p.poll() is None for n, p in self.procs):
            try:
                subprocess.run([find("scancel"), "--partition=debug"], env=self.env,
                               capture_output=True, timeout=15)
                deadline = time.time() + 15
                while time.time() < deadline and subprocess.run(
                        [find("squeue"), "-h"], env=self.env, capture_output=True, text=True,
                        timeout=10).stdout.strip():
                    time.sleep(0.5)
            except (OSError, subprocess.TimeoutExpired):
                pass
        for name, p in reversed(self.procs):
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGTERM)
                except ProcessLookupError:
                    pass
        for name, p in reversed(self.procs):
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                try:
                    os.killpg(p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                p.wait(timeout=10)
        self.procs = []


class SlurmSweep(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        missing = [d for d in ("munged", "slurmctld", "slurmd", "sbatch", "sinfo", "squeue")
                   if not find(d)]
        if missing:
            raise unittest.SkipTest("Slurm/MUNGE not installed (missing %s); run tools/setup-slurm"
                                    % ", ".join(missing))
        cls.tmp = tempfile.TemporaryDirectory(prefix="icepd-slurm-")
        cls.cluster = Cluster(os.path.join(cls.tmp.name, "cluster"))
        os.makedirs(cls.cluster.root)
        atexit.register(cls.cluster.stop)  # also on errors outside unittest's teardown
        signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # ctest timeout -> cleanup
        try:
            cls.cluster.start()
        except Exception as exc:  # cannot start here (no privileges, ports, ...)
            cls.cluster.stop()
            cls.tmp.cleanup()
            raise unittest.SkipTest("Slurm daemons could not start on localhost: %s" % exc)

    @classmethod
    def tearDownClass(cls):
        cls.cluster.stop()
        cls.tmp.cleanup()

    def squeue_ids(self, ids):
        p = subprocess.run([find("squeue"), "-h", "-o", "%i %T", "-j", ",".join(ids)],
                           env=self.cluster.env, capture_output=True, text=True, timeout=20)
        return p.stdout.strip()

    def sweep_with(self, solver, launcher, name, velocities="0.05,0.13", extra=(),
                   require_ok=True, scene_text=lib.BASE_SCENE):
        d = os.path.join(self.tmp.name, name)
        os.makedirs(d)
        base = os.path.join(d, "base.yaml")
        with open(base, "w") as f:
            f.write(scene_text)
        sweep = os.path.join(d, "sweep")
        p = subprocess.run([ir.PY, os.path.join(ir.JOBS, "sweep-generate"), base, "--out",
                            sweep, "--velocities", velocities] + list(extra), capture_output=True, text=True,
                           timeout=60)
        self.assertEqual(p.returncode, 0, p.stderr)
        p = subprocess.run([os.path.join(ir.JOBS, "slurm", "submit-sweep"), sweep, "--ranks",
                            "1", "--time", "00:05:00", "--partition", "debug", "--launcher",
                            launcher, "--bin", solver], env=self.cluster.env,
                           capture_output=True, text=True, timeout=60)
        self.assertEqual(p.returncode, 0, "submit-sweep failed:\n%s\n%s\n%s" % (
            p.stdout, p.stderr, self.cluster.log("slurmctld.log")))
        ids = dict(line.split() for line in p.stdout.split("\n") if line.strip())
        self.assertEqual(set(ids), {"array", "summary"})
        summary_csv = os.path.join(sweep, "summary.csv")
        deadline = time.time() + JOB_TIMEOUT
        while time.time() < deadline:
            if not self.squeue_ids([ids["array"], ids["summary"]]):
                break
            time.sleep(1)
        else:
            self.fail("jobs not finished after %d s: %s\n%s" % (
                JOB_TIMEOUT, self.squeue_ids([ids["array"], ids["summary"]]),
                self.cluster.log("slurmctld.log")))
        logs = "\n".join("== %s\n%s" % (f, ir.read_text(os.path.join(sweep, "slurm", f)))
                         for f in sorted(os.listdir(os.path.join(sweep, "slurm"))))
        cases = ir.read_text(os.path.join(sweep, "cases.txt")).split()
        for c in cases:
            self.assertTrue(os.path.isfile(os.path.join(sweep, c, "out", "run.json")),
                            "%s has no run.json\n%s" % (c, logs))
        self.assertTrue(os.path.isfile(summary_csv), "no summary.csv\n" + logs)
        with open(summary_csv) as f:
            rows = list(csv.DictReader(f))
        self.assertEqual(len(rows), len(cases))
        if require_ok:
            self.assertTrue(all(r["status"] == "ok" for r in rows), rows)
        return sweep, rows

    def test_fake_solver_sweep(self):
        fake = lib.write_fake_solver(self.tmp.name)
        sweep, rows = self.sweep_with(fake, "srun", "fake")
        for r in rows:
            self.assertLess(abs(float(r["damage_zone_ratio"]) - lib.FAKE_RATIO),
                            float(r["damage_zone_ratio_uncertainty"]) + 1e-9, r)
        self.assertEqual(sorted(float(r["velocity_m_s"]) for r in rows), [0.05, 0.13])
        self.assertTrue(os.path.isfile(os.path.join(sweep, "table1.md")))

    def test_real_solver_sweep(self):
        if os.environ.get("ICEPD_REAL_SOLVER") != "1":
            self.skipTest("set ICEPD_REAL_SOLVER=1 to run the real solver under Slurm")
        binary = ir.BIN
        if not os.access(binary, os.X_OK):
            self.fail("ICEPD_REAL_SOLVER=1 but %s is not executable" % binary)
        # a short, coarse run: the record may be too short for a frequency, so only the run,
        # its outputs and the summary rows are checked (analysis may report failure)
        sweep, rows = self.sweep_with(
            binary, os.environ.get("ICEPD_SLURM_LAUNCHER", "srun --mpi=pmix"), "real",
            velocities="0.5,1.0", require_ok=False, scene_text=ir.read_text(
                os.environ["ICEPD_REAL_SCENE"]) if os.environ.get("ICEPD_REAL_SCENE")
            else lib.REAL_SCENE)
        for r in rows:
            self.assertTrue(os.path.isfile(os.path.join(sweep, r["run_dir"], "history.h5")))


if __name__ == "__main__":
    unittest.main()
