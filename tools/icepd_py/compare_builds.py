"""icepd-compare-builds: run one scene with two icepd binaries and compare every per-point
field and every history series bit for bit (the guard for code moves that must not change
results). Exit 0 when all agree, 1 when any differs, 2 on a usage or run error."""

import argparse
import os
import subprocess
import sys
import tempfile

from . import ToolError, require

np = require("numpy")
h5py = require("h5py")

# Datasets whose values depend on the machine's clock or on the rank count of the reduction,
# never on the trajectory: none today. Kept as a named list so an exclusion is explicit.
IGNORED = ()


def datasets(path):
    out = {}
    with h5py.File(path, "r") as f:
        def visit(name, obj):
            if isinstance(obj, h5py.Dataset) and name not in IGNORED:
                out[name] = np.array(obj)
        f.visititems(visit)
    return out


def run(binary, scene, out_dir, ranks, steps, extra):
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    cmd = ["mpirun", "--oversubscribe", "-n", str(ranks), binary, "run", scene, "-o", out_dir,
           "--quiet"]
    if steps:
        cmd += ["-ts_max_steps", str(steps)]
    cmd += list(extra)
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        raise ToolError("%s failed (exit %d):\n%s%s" % (" ".join(cmd), proc.returncode,
                                                         proc.stdout, proc.stderr))


def compare_file(name, dir_a, dir_b):
    """Lines describing every difference between dir_a/name and dir_b/name ([] = identical)."""
    a = datasets(os.path.join(dir_a, name))
    b = datasets(os.path.join(dir_b, name))
    problems = []
    for key in sorted(set(a) | set(b)):
        if key not in a or key not in b:
            problems.append("%s: /%s only in %s" % (name, key, "A" if key in a else "B"))
            continue
        x, y = a[key], b[key]
        if x.dtype != y.dtype or x.shape != y.shape:
            problems.append("%s: /%s dtype/shape %s%s vs %s%s" % (name, key, x.dtype, x.shape,
                                                                 y.dtype, y.shape))
        elif x.tobytes() != y.tobytes():
            if x.dtype.kind == "f":
                diff = np.abs(x.astype(float) - y.astype(float))
                where = np.argwhere(x.view(np.uint8).reshape(x.shape + (-1,))
                                    != y.view(np.uint8).reshape(y.shape + (-1,)))
                problems.append("%s: /%s differs (max |diff| %.3g, first at %s)" %
                                (name, key, np.nanmax(diff), tuple(where[0][:-1])))
            else:
                problems.append("%s: /%s differs" % (name, key))
    return problems, len(a)


def main(argv=None):
    parser = argparse.ArgumentParser(prog="icepd-compare-builds", description=__doc__)
    parser.add_argument("binary_a")
    parser.add_argument("binary_b")
    parser.add_argument("--scene", default=None,
                        help="scene YAML (default: inputs/ice-cylinder-quick.yaml)")
    parser.add_argument("--ranks", type=int, default=2)
    parser.add_argument("--steps", type=int, default=0,
                        help="-ts_max_steps for both runs (default: the scene's end)")
    parser.add_argument("--keep", metavar="DIR", help="keep both runs in DIR/a and DIR/b")
    parser.epilog = "Options after -- go to both icepd runs (e.g. -- --set time.end_time=0.01)."
    argv = list(sys.argv[1:] if argv is None else argv)
    extra = argv[argv.index("--") + 1:] if "--" in argv else []
    args = parser.parse_args(argv[:argv.index("--")] if "--" in argv else argv)
    here = os.path.dirname(os.path.dirname(os.path.dirname(os.path.realpath(__file__))))
    scene = args.scene or os.path.join(here, "inputs", "ice-cylinder-quick.yaml")
    try:
        for b in (args.binary_a, args.binary_b):
            if not os.access(b, os.X_OK):
                raise ToolError("%s is not an executable icepd binary" % b)
        with tempfile.TemporaryDirectory(prefix="icepd-compare-") as tmp:
            top = args.keep or tmp
            dirs = [os.path.join(top, "a"), os.path.join(top, "b")]
            for binary, d in zip((args.binary_a, args.binary_b), dirs):
                if os.path.exists(d):
                    raise ToolError("%s exists; pass another --keep directory" % d)
                run(binary, scene, d, args.ranks, args.steps, extra)
            problems, counted = [], 0
            for name in ("history.h5", "fields.h5"):
                p, n = compare_file(name, *dirs)
                problems += p
                counted += n
    except ToolError as exc:
        print("icepd-compare-builds: %s" % exc, file=sys.stderr)
        return 2
    for p in problems:
        print("DIFFERS " + p)
    print("icepd-compare-builds: %d datasets compared, %d differ (%s, %d ranks%s)" %
          (counted, len(problems), os.path.basename(scene), args.ranks,
           ", %d steps" % args.steps if args.steps else ""))
    return 1 if problems else 0
