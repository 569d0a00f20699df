"""Run the stiff-and-extreme stability matrix through the icepd CLI and write its table.

Every case is a base scene in tests/stability/scenes/ plus --set overrides. A case passes when
it either ran to the end with no NaN and a bounded energy-balance error (run.json
energy_balance_error <= its bound), or was refused up front (exit 2) with a one-line reason
naming the key. Anything else (the run-time guard stopping it, a crash, an unbounded energy
error) fails the case.

    tools/icepd-stability-matrix [--icepd BUILD/icepd] [--out DIR] [--doc docs/stability.md]
                                 [--only NAME,...] [--json FILE]

Exit status 0 when every case passes, 1 otherwise. --doc replaces the part of the file
between the markers <!-- matrix:begin --> and <!-- matrix:end --> with the table.
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

from . import solver

SCENES = os.path.join(solver.REPO, "tests", "stability", "scenes")

# Energy-balance bound of a run that "ran, bounded": symplectic Euler's energy error oscillates
# at O(omega dt) without drift, up to ~10 % on these few-point blocks at the default 0.8 x the
# limit (velocity Verlet: < 1 %); breaking bonds adds the O(dt) error of booking their energy.
BOUND = 0.25

E_PAPER = "120e6"


def case(name, scene, sets=(), expect="ran", bound=BOUND, note=""):
    return {"name": name, "scene": scene, "sets": list(sets), "expect": expect,
            "bound": bound, "note": note}


def matrix():
    c = []
    for e in ("1e6", "120e6", "10e9", "200e9"):
        c.append(case("E=%s Pa" % e, "block.yaml", ["materials.ice.youngs_modulus=" + e]))
    for rho in ("100", "20000"):
        c.append(case("rho=%s kg/m^3" % rho, "block.yaml", ["materials.ice.density=" + rho]))
    c.append(case("E=1e6, rho=20000 (slowest)", "block.yaml",
                  ["materials.ice.youngs_modulus=1e6", "materials.ice.density=20000"]))
    c.append(case("E=200e9, rho=100 (fastest)", "block.yaml",
                  ["materials.ice.youngs_modulus=200e9", "materials.ice.density=100"]))
    for m in ("2", "3.015", "5"):
        c.append(case("delta/dx=%s" % m, "block.yaml", ["lattice.horizon_factor=" + m]))
    for model in ("lps", "correspondence"):
        for nu in ("0", "0.25", "0.45"):
            c.append(case("%s nu=%s" % (model, nu), "block.yaml",
                          ["materials.ice.model=" + model, "materials.ice.poisson_ratio=" + nu]))
    c.append(case("velocity Verlet, E=200e9", "block.yaml",
                  ["materials.ice.youngs_modulus=200e9", "time.integrator=velocity_verlet"],
                  bound=0.02))
    c.append(case("explicit dt 1.05 x limit, no opt-in", "block.yaml",
                  ["time.dt=2.505e-5"], expect="refused"))
    c.append(case("PMB nu=0.45 (PMB is nu=1/4 in 3D)", "block.yaml",
                  ["materials.ice.poisson_ratio=0.45"], note="k = E/(3(1-2 nu)) still used"))
    plate = ["bodies.0.shape.max=[0.08,0.08,0.01]", "boundaries.0.region.sides=[xmin]"]
    c.append(case("plate one layer thick (pmb)", "block.yaml", plate))
    c.append(case("plate one layer thick (lps)", "block.yaml",
                  plate + ["materials.ice.model=lps", "materials.ice.poisson_ratio=0.3"]))
    c.append(case("singular shape tensor: one-layer plate (correspondence)", "block.yaml",
                  plate + ["materials.ice.model=correspondence",
                           "materials.ice.poisson_ratio=0.3"], expect="refused",
                  note="every shape tensor is singular: the term sets no limit, so auto dt "
                       "is refused"))
    c.append(case("fully damaged region (s_c = 1e-9, pmb)", "block.yaml",
                  ["materials.ice.failure={type: critical_stretch, critical_stretch: 1e-9}"]))
    c.append(case("fully damaged region (s_c = 1e-9, lps)", "block.yaml",
                  ["materials.ice.model=lps", "materials.ice.poisson_ratio=0.3",
                   "materials.ice.failure={type: critical_stretch, critical_stretch: 1e-9}"]))
    c.append(case("fully damaged region (E_cr = 1e-9, correspondence)", "block.yaml",
                  ["materials.ice.model=correspondence", "materials.ice.poisson_ratio=0.3",
                   "materials.ice.failure={type: equivalent_strain, "
                   "critical_equivalent_strain: 1e-9}"]))
    c.append(case("a point with no bonds next to a block", "isolated.yaml"))
    c.append(case("only points with no bonds, dt auto", "isolated.yaml",
                  ["bodies.0.shape.max=[0.01,0.01,0.01]"], expect="refused"))
    c.append(case("only points with no bonds, explicit dt", "isolated.yaml",
                  ["bodies.0.shape.max=[0.01,0.01,0.01]", "time.dt=1e-5"]))
    for v in ("0.001", "1", "20"):
        c.append(case("pile %s m/s" % v, "pile.yaml",
                      ["bodies.1.motion.velocity=[%s,0,0]" % v]))
    return c


def run_case(icepd, out_root, c, timeout):
    out = os.path.join(out_root, c["name"].replace(" ", "_").replace("/", "-")
                       .replace(",", "").replace("(", "").replace(")", "").replace("=", "-"))
    cmd = solver.command(icepd, "run", os.path.join(SCENES, c["scene"]), c["sets"]) + [
        "-o", out, "--overwrite", "--quiet"]
    t0 = time.time()
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                           env=solver.mpi_env())
        rc, err = p.returncode, p.stderr
    except subprocess.TimeoutExpired:
        rc, err = -1, "timed out after %d s" % timeout
    r = dict(c, rc=rc, wall_s=time.time() - t0, reason="", energy_balance_error=None,
             dt=None, governing=None, steps=None)
    errors = [l for l in err.splitlines() if l.startswith("icepd: error")]
    r["reason"] = errors[0][len("icepd: error: "):] if errors else ""
    rj = os.path.join(out, "run.json")
    if rc == 0 and os.path.isfile(rj):
        with open(rj) as f:
            j = json.load(f)
        r.update(energy_balance_error=j.get("energy_balance_error"), dt=j.get("dt"),
                 governing=j.get("dt_governing_term"), steps=j.get("steps"))
        e = r["energy_balance_error"]
        bounded = e is not None and e == e and e <= c["bound"]
        r["outcome"] = "ran, bounded" if bounded else "ran, UNBOUNDED energy error"
    elif rc == 2 and r["reason"] and "\n" not in r["reason"]:
        r["outcome"] = "refused with reason"
    elif rc == 3:
        r["outcome"] = "STOPPED BY GUARD"
    else:
        r["outcome"] = "FAILED (exit %d)" % rc
        if not r["reason"]:
            r["reason"] = (err.strip().splitlines() or [""])[-1]
    ok_outcome = {"ran": "ran, bounded", "refused": "refused with reason"}[c["expect"]]
    r["pass"] = r["outcome"] == ok_outcome
    return r


def table(rows):
    head = ("| case | overrides | outcome | energy error (bound) | dt (s) | governing term | "
            "wall (s) | reason / note |\n|---|---|---|---|---|---|---|---|\n")
    lines = []
    for r in rows:
        e = r["energy_balance_error"]
        es = "%.3g (%.2g)" % (e, r["bound"]) if e is not None else "—"
        dt = "%.3g" % r["dt"] if r["dt"] else "—"
        mark = "" if r["pass"] else " **(expected %s)**" % r["expect"]
        why = (r["reason"] or r["note"]).replace("|", "\\|")
        sets = "<br>".join("`%s`" % s for s in r["sets"]) or "—"
        lines.append("| %s | `%s` %s | %s%s | %s | %s | %s | %.1f | %s |" % (
            r["name"], r["scene"], sets, r["outcome"], mark, es, dt, r["governing"] or "—",
            r["wall_s"], why))
    return head + "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(prog="icepd-stability-matrix",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--icepd", default=solver.default_icepd())
    ap.add_argument("--out", help="run directories (default: a temporary directory, removed)")
    ap.add_argument("--doc", help="Markdown file whose matrix section is replaced")
    ap.add_argument("--json", help="write the results as JSON here")
    ap.add_argument("--only", help="comma-separated case names")
    ap.add_argument("--timeout", type=float, default=120)
    a = ap.parse_args(argv)
    cases = matrix()
    if a.only:
        want = set(a.only.split(","))
        cases = [c for c in cases if c["name"] in want]
    out_root = a.out or tempfile.mkdtemp(prefix="icepd-matrix-")
    os.makedirs(out_root, exist_ok=True)
    rows = []
    t0 = time.time()
    try:
        for c in cases:
            r = run_case(a.icepd, out_root, c, a.timeout)
            rows.append(r)
            print("%-55s %-28s %s" % (r["name"], r["outcome"], "" if r["pass"] else "<-- FAIL"),
                  flush=True)
    finally:
        if not a.out:
            shutil.rmtree(out_root, ignore_errors=True)
    total = time.time() - t0
    text = table(rows)
    text += "\n%d cases, %d pass, %.0f s total (`%s`).\n" % (
        len(rows), sum(r["pass"] for r in rows), total, os.path.basename(a.icepd))
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"rows": rows, "total_s": total}, f, indent=1)
    if a.doc:
        with open(a.doc) as f:
            doc = f.read()
        b, e = "<!-- matrix:begin -->", "<!-- matrix:end -->"
        if b in doc and e in doc:
            doc = doc[:doc.index(b) + len(b)] + "\n" + text + doc[doc.index(e):]
        else:
            doc += "\n" + b + "\n" + text + e + "\n"
        with open(a.doc, "w") as f:
            f.write(doc)
    else:
        sys.stdout.write(text)
    return 0 if all(r["pass"] for r in rows) else 1
