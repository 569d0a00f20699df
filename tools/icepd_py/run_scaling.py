"""run-scaling strong|weak --out DIR [options]: a strong- or weak-scaling study without a scheduler
(or, with --only-ranks and --launcher srun, one case inside a Slurm job: jobs/scaling/scaling.sbatch).

strong: the same scene on each rank count.
weak:   points per rank fixed: body 0 (a box) is grown along one axis by the rank count,
        bodies.0.shape.max[axis] = min[axis] + R * (max[axis] - min[axis]), via --set, so the
        default plate (tests/benchmarks/plate.yaml, 60,000 points) has 60,000 R points on R ranks.

Each case runs `LAUNCHER -n R ICEPD_BIN run SCENE -o DIR/MODE-npR/out --set time.steps=N ...`
and writes DIR/MODE-npR/case.json (mode, ranks, overrides). run.json holds wall_time_s and
cpu_time_s (busiest rank) of the stepping loop. For solvers older than cpu_time_s, --cpu-time
runs each rank under GNU time, twice (WARM steps and WARM + N steps), and DIR/MODE-npR/cpu.json
records the busiest rank's CPU seconds per step with set-up subtracted. Resumable: a case whose out/run.json (and cpu.json with --cpu-time)
exists is skipped. Then `tools/icepd-scaling DIR` makes the table and the plot.

Environment: ICEPD_BIN (default <repo>/build/icepd), ICEPD_MPIEXEC (default mpirun; may carry
options such as "mpirun --oversubscribe").
"""
import argparse
import json
import os
import subprocess
import sys

from . import main_wrapper, solver

REPO = solver.REPO
WARM = 2


def env():
    # Waiting ranks yield their core rather than spin (matters on shared or oversubscribed nodes).
    return solver.mpi_env(OMPI_MCA_mpi_yield_when_idle=1)


def body0_box(scene_path, sets, icepd):
    """Body 0's box in the resolved scene (`icepd scene SCENE --set ...`)."""
    shape = solver.resolve_scene(scene_path, sets, icepd=icepd)["bodies"][0]["shape"]
    if shape.get("type") != "box":
        sys.exit("run-scaling: weak scaling grows body 0, which must be a box")
    return [float(v) for v in shape["min"]], [float(v) for v in shape["max"]]


def run_case(args, mode, ranks):
    case = os.path.join(args.out, "%s-np%d" % (mode, ranks))
    out = os.path.join(case, "out")
    done = os.path.exists(os.path.join(out, "run.json")) and (
        not args.cpu_time or os.path.exists(os.path.join(case, "cpu.json")))
    if done:
        print("run-scaling: %s on %d ranks done, skipped" % (mode, ranks), flush=True)
        return 0
    os.makedirs(case, exist_ok=True)
    overrides = list(args.set or [])
    if mode == "weak":
        lo, hi = args.extent_min, args.extent_max
        grown = list(hi)
        a = "xyz".index(args.axis)
        grown[a] = lo[a] + ranks * (hi[a] - lo[a])
        overrides.append("bodies.0.shape.max=[%r,%r,%r]" % tuple(grown))
    with open(os.path.join(case, "case.json"), "w") as f:
        json.dump({"mode": mode, "ranks": ranks, "scene": os.path.abspath(args.scene),
                   "steps": args.steps, "overrides": overrides}, f, indent=1)
    launcher = args.launcher.split() + ["-n", str(ranks)]
    cpu = []
    for n in ([WARM] if args.cpu_time else []) + [args.steps]:
        target = out if n == args.steps else os.path.join(case, "warm")
        cmd = [args.icepd, "run", args.scene, "-o", target, "--overwrite", "--quiet",
               "--set", "time.steps=%d" % n]
        for o in overrides:
            cmd += ["--set", o]
        if args.cpu_time:
            base = os.path.join(case, "time-%d" % n)
            cmd = ["sh", "-c", '/usr/bin/time -f "%%U %%S %%M" -o "%s.${OMPI_COMM_WORLD_RANK:-'
                   '${PMI_RANK:-${SLURM_PROCID:-0}}}" "$@"' % base, "sh"] + cmd
        print("run-scaling: %s" % " ".join(launcher + cmd), flush=True)
        with open(os.path.join(case, "solver.log"), "a") as log:
            rc = subprocess.call(launcher + cmd, stdout=log, stderr=subprocess.STDOUT, env=env())
        if rc != 0:
            print("run-scaling: %s on %d ranks failed (%d), see %s/solver.log"
                  % (mode, ranks, rc, case), file=sys.stderr)
            return 1
        if args.cpu_time:
            per_rank = []
            for r in range(ranks):
                with open("%s.%d" % (base, r)) as f:
                    u, s, m = f.read().split()[-3:]
                per_rank.append({"cpu_s": float(u) + float(s), "max_rss_kb": int(m)})
            cpu.append(per_rank)
    if args.cpu_time:
        per_step = max(b["cpu_s"] - a["cpu_s"] for a, b in zip(cpu[0], cpu[1])) / (
            args.steps - WARM)
        with open(os.path.join(case, "cpu.json"), "w") as f:
            json.dump({"cpu_s_per_step": per_step, "warm_steps": WARM, "steps": args.steps,
                       "per_rank": cpu}, f, indent=1)
    return 0


def run(argv=None):
    ap = argparse.ArgumentParser(prog="run-scaling", description=__doc__.split("\n\n")[0])
    ap.add_argument("mode", choices=["strong", "weak"])
    ap.add_argument("--out", required=True, help="study directory")
    ap.add_argument("--scene", default=os.path.join(REPO, "tests", "benchmarks", "plate.yaml"))
    ap.add_argument("--ranks", default="1,2", help="comma-separated rank counts (default 1,2)")
    ap.add_argument("--only-ranks", type=int, help="run just this rank count (Slurm jobs)")
    ap.add_argument("--steps", type=int, default=50, help="steps per case (default 50)")
    ap.add_argument("--axis", default="y", choices=list("xyz"),
                    help="weak scaling: axis along which body 0 grows (default y)")
    ap.add_argument("--extent", help="weak scaling: body 0 box at one rank as "
                    "xmin,ymin,zmin,xmax,ymax,zmax (default: read from the scene)")
    ap.add_argument("--set", action="append", metavar="KEY=VALUE",
                    help="extra scene override for every case (repeatable)")
    ap.add_argument("--cpu-time", action="store_true",
                    help="also measure CPU s/step per rank (two runs per case)")
    ap.add_argument("--icepd", default=solver.default_icepd())
    ap.add_argument("--launcher", default=os.environ.get("ICEPD_MPIEXEC", "mpirun"))
    args = ap.parse_args(argv)
    if args.cpu_time and args.steps <= WARM:
        sys.exit("run-scaling: --cpu-time needs --steps > %d" % WARM)
    if args.mode == "weak":
        if args.extent:
            v = [float(t) for t in args.extent.split(",")]
            if len(v) != 6:
                sys.exit("run-scaling: --extent takes 6 numbers")
            args.extent_min, args.extent_max = v[:3], v[3:]
        else:
            args.extent_min, args.extent_max = body0_box(args.scene, args.set or [], args.icepd)
    os.makedirs(args.out, exist_ok=True)
    ranks = [args.only_ranks] if args.only_ranks else [int(r) for r in args.ranks.split(",")]
    status = 0
    for r in ranks:
        status |= run_case(args, args.mode, r)
    return status


def main(argv=None):
    return main_wrapper("run-scaling", run, argv)
