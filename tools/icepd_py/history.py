"""Read RUN_DIR/history.h5 (solver time series) with errors that name file and dataset."""

import os

from . import ToolError, require

np = require("numpy")
h5py = require("h5py")

OPTIONAL_SERIES = ("kinetic_energy", "strain_energy", "contact_energy", "external_work",
                   "damaged_fraction")


class History:
    def __init__(self, path):
        self.path = path
        self.time = None
        self.forces = {}        # body -> (n, 3)
        self.positions = {}     # body -> (n, 3)
        self.series = {}        # optional scalar series


def load(run_dir):
    path = os.path.join(run_dir, "history.h5")
    if not os.path.isdir(run_dir):
        raise ToolError("run directory %s does not exist" % run_dir)
    if not os.path.isfile(path):
        raise ToolError("%s not found (the solver writes it; is the run finished?)" % path)
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise ToolError("%s: cannot open as HDF5 (%s)" % (path, exc))
    h = History(path)
    with f:
        if "time" not in f or not isinstance(f["time"], h5py.Dataset):
            raise ToolError("%s: dataset 'time' is missing" % path)
        h.time = np.asarray(f["time"][...], dtype=float).reshape(-1)
        n = h.time.size
        if "force" not in f or not isinstance(f["force"], h5py.Group):
            raise ToolError("%s: group 'force' (datasets force/<body>, shape (n,3)) is missing"
                            % path)
        for name, ds in f["force"].items():
            if not isinstance(ds, h5py.Dataset):
                continue
            a = np.asarray(ds[...], dtype=float)
            if a.ndim == 1:
                a = a.reshape(-1, 1) if a.size == n else a
            if a.shape[0] != n or a.ndim != 2 or a.shape[1] not in (1, 3):
                raise ToolError("%s: dataset 'force/%s' has shape %s, expected (%d, 3) to match "
                                "'time'" % (path, name, a.shape, n))
            if a.shape[1] == 1:
                a = np.hstack([a, np.zeros((n, 2))])
            h.forces[name] = a
        if not h.forces:
            raise ToolError("%s: group 'force' contains no datasets (expected force/<body>)"
                            % path)
        if "pile_position" in f and isinstance(f["pile_position"], h5py.Group):
            for name, ds in f["pile_position"].items():
                a = np.asarray(ds[...], dtype=float)
                if a.ndim == 2 and a.shape == (n, 3):
                    h.positions[name] = a
        for key in OPTIONAL_SERIES:
            if key in f and isinstance(f[key], h5py.Dataset):
                a = np.asarray(f[key][...], dtype=float).reshape(-1)
                if a.size == n:
                    h.series[key] = a
    if n < 8:
        raise ToolError("%s: dataset 'time' has only %d samples; need at least 8" % (path, n))
    if not np.all(np.isfinite(h.time)):
        raise ToolError("%s: dataset 'time' contains non-finite values" % path)
    return h
