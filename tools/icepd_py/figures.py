"""PNG figures (matplotlib, Agg backend): force history, spectrum, field top views, delta/h."""

import os

from . import require

matplotlib = require("matplotlib")
matplotlib.use("Agg")
plt = require("matplotlib.pyplot")
np = require("numpy")
h5py = require("h5py")


def _save(fig, path):
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _title(result):
    v = result.get("velocity_m_s")
    return "%s (v = %.0f mm/s)" % (os.path.basename(os.path.abspath(result["run_dir"])),
                                   1000 * v) if v else os.path.basename(result["run_dir"])


def force_history(result, arrays, path):
    """Raw and low-pass filtered ice force vs time (paper Figs. 5-10)."""
    t, raw, filt = arrays["t"], arrays["raw"], arrays["filtered"]
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(t, raw / 1e3, color="0.7", lw=0.6, label="raw")
    ax.plot(t, filt / 1e3, color="C0", lw=1.2,
            label="%s %g Hz low-pass (order %d)" % ("zero-phase Butterworth",
                                                    result["cutoff_Hz"] or 0,
                                                    result["filter"]["order"]))
    t0, t1 = arrays["window"]
    ax.axvspan(t0, t1, color="C1", alpha=0.08, label="crushing phase")
    ax.axhline(result["mean_force_N"] / 1e3, color="C3", ls="--", lw=1,
               label="mean %.3g kN" % (result["mean_force_N"] / 1e3))
    ax.set_xlabel("time (s)")
    ax.set_ylabel("ice force (kN)")
    ax.set_title("Ice force, %s" % _title(result))
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def force_spectrum(result, arrays, path):
    """Amplitude spectrum with the characteristic frequency marked (paper Figs. 17-22)."""
    f, amp = arrays["f"], arrays["amp"]
    fmax = min(f[-1], 2 * arrays["fmax"]) if arrays["fmax"] else f[-1]
    sel = (f > 0) & (f <= fmax)
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(f[sel], amp[sel] / 1e3, color="C0", lw=1)
    fp = result["frequency_Hz"]
    ax.axvline(fp, color="C3", ls="--", lw=1,
               label="f = %.3g $\\pm$ %.2g Hz" % (fp, result["frequency_uncertainty_Hz"]))
    ax.plot([fp], [arrays["apeak"] / 1e3], "o", color="C3")
    ax.axvspan(0, arrays["fmin"], color="0.5", alpha=0.15, label="excluded (< f_min)")
    ax.set_xlim(0, fmax)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("amplitude (kN)")
    ax.set_title("FFT of ice force, %s" % _title(result))
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def snapshot_steps(fields_path):
    with h5py.File(fields_path, "r") as f:
        groups = [g for g in f if g.startswith("step_") and isinstance(f[g], h5py.Group)]
    return sorted(groups, key=lambda g: int(g[5:]) if g[5:].isdigit() else -1)


def choose_steps(groups, spec, count=4):
    """spec: None/'auto' (count evenly spaced incl. last), 'all', 'none', or '100,2000'."""
    if not groups or spec == "none":
        return []
    if spec in (None, "auto"):
        if len(groups) <= count:
            return groups
        idx = np.unique(np.round(np.linspace(0, len(groups) - 1, count)).astype(int))
        return [groups[i] for i in idx]
    if spec == "all":
        return groups
    want = []
    for tok in str(spec).split(","):
        tok = tok.strip()
        if tok:
            want.append("step_%08d" % int(tok))
    missing = [w for w in want if w not in groups]
    if missing:
        raise ValueError("fields.h5 has no snapshot %s (available: %s)" % (
            ", ".join(missing), ", ".join(g[5:].lstrip("0") or "0" for g in groups)))
    return want


def _rigid_ids(f, body_ds, scene_names, scene_rigid):
    """Body ids of rigid bodies: names from the 'bodies' attribute (of the body dataset or the
    file) mapped through the scene's rigid flags; else the scene's body order."""
    rigid_by_name = dict(zip(scene_names or [], scene_rigid or []))
    names = None
    for holder in ((body_ds.attrs if body_ds is not None else {}), f.attrs):
        if "bodies" in holder:
            names = [n.decode() if isinstance(n, bytes) else str(n) for n in holder["bodies"]]
            break
    if names is not None and rigid_by_name:
        return [i for i, n in enumerate(names) if rigid_by_name.get(n)]
    return [i for i, r in enumerate(scene_rigid or []) if r]


def field_top_views(run_dir, out_dir, spec=None, scene_names=None, scene_rigid=None):
    """Top views (x-y scatter of current positions) of damage and von Mises stress.
    position and body may be per snapshot or once at the file root (shared by snapshots)."""
    path = os.path.join(run_dir, "fields.h5")
    written, notes = [], []
    if not os.path.isfile(path):
        return written, ["%s not found: no field figures" % path]
    groups = snapshot_steps(path)
    steps = choose_steps(groups, spec)
    with h5py.File(path, "r") as f:
        for g in steps:
            grp = f[g]
            pos = grp["position"] if "position" in grp else f.get("position")
            if not isinstance(pos, h5py.Dataset):
                notes.append("%s: no dataset %s/position or /position, snapshot skipped"
                             % (path, g))
                continue
            x = np.asarray(pos[...], dtype=float)
            if "displacement" in grp:
                x = x + np.asarray(grp["displacement"][...], dtype=float)
            body_ds = grp["body"] if "body" in grp else f.get("body")
            body_ds = body_ds if isinstance(body_ds, h5py.Dataset) else None
            body = np.asarray(body_ds[...]) if body_ds is not None else None
            rigid_ids = _rigid_ids(f, body_ds, scene_names, scene_rigid)
            tval = grp.attrs.get("time")
            step = int(grp.attrs.get("step", int(g[5:])))
            for key, label, cmap in (("damage", "damage (-)", "jet"),
                                     ("von_mises_stress", "von Mises stress (MPa)", "jet")):
                if key not in grp:
                    notes.append("%s: %s/%s missing, figure skipped" % (path, g, key))
                    continue
                val = np.asarray(grp[key][...], dtype=float)
                if val.shape[0] != x.shape[0]:
                    notes.append("%s: %s/%s has %d values for %d points, skipped"
                                 % (path, g, key, val.shape[0], x.shape[0]))
                    continue
                if key == "von_mises_stress":
                    val = val / 1e6
                fig, ax = plt.subplots(figsize=(6.5, 5.5))
                mask = np.ones(val.size, bool)
                # marker area shrinks with the point count (coarse lattices stay readable)
                ms = float(np.clip(2.0e4 / max(1, val.size), 2.0, 40.0))
                if body is not None and body.shape[0] == x.shape[0] and rigid_ids:
                    rig = np.isin(body, rigid_ids)
                    ax.scatter(x[rig, 0], x[rig, 1], s=ms, c="0.3", marker="s", lw=0,
                               label="rigid body")
                    mask = ~rig
                order = np.argsort(val[mask])  # high values drawn last (on top)
                xs, vs = x[mask][order], val[mask][order]
                kw = {"vmin": 0.0, "vmax": 1.0} if key == "damage" else {}
                sc = ax.scatter(xs[:, 0], xs[:, 1], c=vs, s=ms, cmap=cmap, lw=0, **kw)
                fig.colorbar(sc, ax=ax, label=label)
                ax.set_aspect("equal")
                ax.set_xlabel("x (m)")
                ax.set_ylabel("y (m)")
                ax.set_title("%s, step %d%s" % (key.replace("_", " "), step,
                                                "" if tval is None else ", t = %.4g s" % tval))
                written.append(_save(fig, os.path.join(out_dir, "%s_step%08d.png" % (key, step))))
    return written, notes


def delta_ratio_vs_velocity(rows, path):
    """delta/h vs pile velocity with error bars and the paper's 0.15-0.2 band (Fig. 24)."""
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.axhspan(0.15, 0.20, color="C2", alpha=0.15, label="paper: 0.15-0.2 (Liu et al. 2017)")
    v = np.array([r["velocity_m_s"] for r in rows], dtype=float) * 1e3
    q = np.array([r["damage_zone_ratio"] for r in rows], dtype=float)
    e = np.array([r.get("damage_zone_ratio_uncertainty") or 0 for r in rows], dtype=float)
    ax.errorbar(v, q, yerr=e, fmt="o", color="C0", capsize=3, label="icepd")
    ax.set_xlabel("pile velocity (mm/s)")
    ax.set_ylabel("damage zone length / ice thickness, $\\delta/h$ (-)")
    ax.set_ylim(0, max(0.3, float(np.nanmax(q + e)) * 1.15 if q.size else 0.3))
    ax.set_xlim(0, max(1100, float(np.nanmax(v)) * 1.1 if v.size else 1100))
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title("Damage zone length ratio vs velocity (cf. paper Fig. 24)")
    return _save(fig, path)


def frequency_vs_velocity(rows, path):
    """Characteristic frequency vs pile velocity with error bars, and the lines f = v / (r h)
    of the paper's delta/h band r = 0.15-0.2 (delta = v / f) for the cases' thickness."""
    fig, ax = plt.subplots(figsize=(7, 4.5))
    v = np.array([r["velocity_m_s"] for r in rows], dtype=float)
    f = np.array([r["frequency_Hz"] for r in rows], dtype=float)
    e = np.array([r.get("frequency_uncertainty_Hz") or 0 for r in rows], dtype=float)
    h = np.array([r.get("thickness_m") or np.nan for r in rows], dtype=float)
    vmax = max(1.1, float(np.nanmax(v)) * 1.1 if v.size else 1.1)
    if np.isfinite(h).any():
        hh = float(np.nanmedian(h))
        vv = np.linspace(0.0, vmax, 50)
        ax.fill_between(vv * 1e3, vv / (0.20 * hh), vv / (0.15 * hh), color="C2", alpha=0.15,
                        label="f = v / (δ/h · h), δ/h = 0.15-0.2 (paper), h = %g m" % hh)
    ax.errorbar(v * 1e3, f, yerr=e, fmt="o", color="C0", capsize=3, label="icepd")
    ax.set_xlabel("pile velocity (mm/s)")
    ax.set_ylabel("characteristic frequency f (Hz)")
    ax.set_xlim(0, vmax * 1e3)
    ax.set_ylim(0, None)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title("Characteristic ice-failure frequency vs velocity (cf. paper Figs. 17-23)")
    return _save(fig, path)
