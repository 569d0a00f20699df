"""icepd-scaling DIR [DIR...] [--out PREFIX]: scaling table and plot from run.json files.

Reads every run.json under the given directories (as jobs/scaling/run-scaling writes them:
DIR/MODE-npR/out/run.json with DIR/MODE-npR/case.json giving the mode; a run.json without
case.json counts as strong scaling if all such runs have the same number of points, else weak).
Per mode, against the smallest rank count R0 (usually 1), with t = wall s/step of the stepping
loop (run.json wall_time_s / steps):
  strong: speed-up t0 / t, efficiency = t0 R0 / (t R)
  weak:   efficiency = (t0 / n0) / (t / n) with n = points per rank (1 when n scales exactly)
The same efficiencies from the busiest rank's CPU s/step of the stepping loop (run.json
cpu_time_s, or cpu.json from run-scaling --cpu-time for older solvers) are added: what a
loaded, shared box still measures.

Writes PREFIX.csv, PREFIX.md (markdown table) and PREFIX.png (efficiency against ranks);
PREFIX defaults to DIR/scaling for one directory.
"""
import argparse
import csv
import glob
import json
import os
import sys


def load_runs(dirs):
    runs = []
    for d in dirs:
        for path in sorted(glob.glob(os.path.join(d, "**", "run.json"), recursive=True)):
            with open(path) as f:
                run = json.load(f)
            case_dir = os.path.dirname(os.path.dirname(path))
            case, cpu = {}, {}
            for name, target in (("case.json", case), ("cpu.json", cpu)):
                for where in (case_dir, os.path.dirname(path)):
                    p = os.path.join(where, name)
                    if os.path.exists(p):
                        with open(p) as f:
                            target.update(json.load(f))
                        break
            if os.path.basename(os.path.dirname(path)) == "warm":
                continue  # the short run of a --cpu-time pair
            runs.append({"path": path, "mode": case.get("mode"), "ranks": int(run["ranks"]),
                         "points": int(run["points"]), "bonds": int(run.get("bonds", 0)),
                         "steps": int(run["steps"]),
                         "wall_s_per_step": run["wall_time_s"] / max(1, run["steps"]),
                         "cpu_s_per_step": run["cpu_time_s"] / max(1, run["steps"])
                         if "cpu_time_s" in run else cpu.get("cpu_s_per_step")})
    unknown = [r for r in runs if not r["mode"]]
    if unknown:
        guess = "strong" if len({r["points"] for r in unknown}) == 1 else "weak"
        for r in unknown:
            r["mode"] = guess
    return runs


def table(runs):
    rows = []
    for mode in ("strong", "weak"):
        group = sorted((r for r in runs if r["mode"] == mode), key=lambda r: r["ranks"])
        if not group:
            continue
        ref = group[0]
        for r in group:
            row = {"mode": mode, "ranks": r["ranks"], "points": r["points"],
                   "points_per_rank": r["points"] / r["ranks"],
                   "wall_s_per_step": r["wall_s_per_step"]}
            for key in ("wall", "cpu"):
                t, t0 = r[key + "_s_per_step"], ref[key + "_s_per_step"]
                if t is None or t0 is None or t <= 0:
                    row[key + "_efficiency"] = None
                    continue
                if mode == "strong":
                    row[key + "_speedup"] = t0 / t
                    row[key + "_efficiency"] = t0 * ref["ranks"] / (t * r["ranks"])
                else:
                    n0 = ref["points"] / ref["ranks"]
                    n = r["points"] / r["ranks"]
                    row[key + "_efficiency"] = (t0 / n0) / (t / n)
            row["cpu_s_per_step"] = r["cpu_s_per_step"]
            rows.append(row)
    return rows


def fmt(v, spec):
    return "-" if v is None else format(v, spec)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="icepd-scaling", description=__doc__.split("\n\n")[0])
    ap.add_argument("dirs", nargs="+", metavar="DIR")
    ap.add_argument("--out", help="output prefix (default DIR/scaling)")
    ap.add_argument("--no-plot", action="store_true")
    args = ap.parse_args(argv)
    runs = load_runs(args.dirs)
    if not runs:
        sys.exit("icepd-scaling: no run.json under %s" % " ".join(args.dirs))
    rows = table(runs)
    prefix = args.out or os.path.join(args.dirs[0], "scaling")
    keys = ["mode", "ranks", "points", "points_per_rank", "wall_s_per_step", "wall_speedup",
            "wall_efficiency", "cpu_s_per_step", "cpu_speedup", "cpu_efficiency"]
    with open(prefix + ".csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k) for k in keys})
    lines = ["| mode | ranks | points | points/rank | wall s/step | wall efficiency | "
             "CPU s/step | CPU efficiency |", "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append("| %s | %d | %d | %.0f | %s | %s | %s | %s |" % (
            r["mode"], r["ranks"], r["points"], r["points_per_rank"],
            fmt(r["wall_s_per_step"], ".5f"), fmt(r.get("wall_efficiency"), ".1%"),
            fmt(r.get("cpu_s_per_step"), ".5f"), fmt(r.get("cpu_efficiency"), ".1%")))
    md = "\n".join(lines) + "\n"
    with open(prefix + ".md", "w") as f:
        f.write(md)
    sys.stdout.write(md)
    if not args.no_plot:
        try:
            import matplotlib
            matplotlib.use("Agg")
            import matplotlib.pyplot as plt
        except ImportError:
            sys.exit("icepd-scaling: the plot needs python3-matplotlib (or pass --no-plot)")
        fig, ax = plt.subplots(figsize=(5.5, 3.8))
        for mode in ("strong", "weak"):
            for key, style in (("wall", "-o"), ("cpu", "--s")):
                pts = [(r["ranks"], r[key + "_efficiency"]) for r in rows
                       if r["mode"] == mode and r.get(key + "_efficiency") is not None]
                if pts:
                    ax.plot(*zip(*pts), style, label="%s (%s time)" % (mode, key))
        ax.set_xscale("log", base=2)
        ax.set_xlabel("MPI ranks")
        ax.set_ylabel("parallel efficiency")
        ax.axhline(1.0, color="0.7", lw=0.8)
        ax.axhline(0.9, color="0.7", lw=0.8, ls=":")
        ax.set_ylim(0, 1.15)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(prefix + ".png", dpi=120)
    print("icepd-scaling: wrote %s.csv, %s.md%s" % (prefix, prefix,
                                                    "" if args.no_plot else ", %s.png" % prefix))
    return 0
