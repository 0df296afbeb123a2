"""Chapter 4 figures: one run (Figs 4.1b-4.4) and the 3D pictures (Figs 4.5-4.10, 7.11, A.2-A.6)."""
from __future__ import annotations

import numpy as np
import pandas as pd

from ...analysis import elastic_window
from ...config import DEFAULTS, flat_list
from ..aggregate import Study
from .base import (
    CRACK_KEYS,
    FORCE,
    STIFF,
    _colors,
    _contact_time,
    _done_with,
    _figure,
    _filtered,
    _first,
    _fmt,
    _force_history,
    _legend,
    _linfit,
    _representative,
    _series,
    _series_order,
    _thin,
    _title,
    _who,
    _Writer,
    read_timeseries,
)


def _specimen_histories(study: Study, w: _Writer, most: int = 10):
    """Fig 4.1b: the filtered force histories of (up to) ten specimens of one sweep point
    (the one with the most finished runs): the scatter between random packings."""
    done = _done_with(study, FORCE)
    if len(done) < 2:
        return
    keys = [k for k, c in study.swept.items() if c in study.group_columns]
    labels = _series(study, done, keys) if keys else pd.Series("all", index=done.index)
    top = labels.value_counts().idxmax()
    grp = done[labels.to_numpy() == top]
    if len(grp) < 2:
        return
    grp = grp.sort_values("seed") if "seed" in grp else grp
    fig, ax = _figure()
    ax = ax[0, 0]
    cols = _colors(min(len(grp), most), ordered=False)
    rows = []
    for c, (_, r) in zip(cols, grp.head(most).iterrows()):
        h = _force_history(r)
        if h is None:
            continue
        tt, f = h
        ax.plot(tt, f / 1e3, color=c, lw=1.1,
                label=f"seed {r.get('seed')}: {float(r[FORCE]) / 1e3:.3g} kN"
                if np.isfinite(float(r[FORCE])) else f"seed {r.get('seed')}: not fractured")
        rows += [{"job_id": r["job_id"], "seed": r.get("seed"), "time_since_contact_ms": x,
                  "force_filtered_kN": y} for x, y in zip(tt, f / 1e3)]
    if not rows:
        return
    ax.set_xlabel("Time since first contact (ms)")
    ax.set_ylabel("Filtered rod force (kN)")
    _legend(ax, len(grp.head(most)))
    where = "" if top == "all" else f" ({top})"
    _title(fig, f"Force histories of {min(len(grp), most)} specimens{where}")
    w.add(fig, pd.DataFrame(rows), "fig4.1b_force_histories_of_specimens", "Fig. 4.1b",
          "Force histories of several specimens",
          f"Filtered rod force of {min(len(grp), most)} specimens (random packings, one seed "
          f"each) of one sweep point{where}; the legend gives each fracture force.")


def fig_single(study: Study, w: _Writer):
    """Figs 4.2-4.4 for the median-force job of the campaign, and 4.1b."""
    _specimen_histories(study, w)
    done = _done_with(study, FORCE)
    rep = None
    cands = done.copy()
    while len(cands):
        r = _representative(cands)
        ts = read_timeseries(r["out_dir"])
        if ts is not None and {"time_ms", "rod_force_N"} <= set(ts.columns) and len(ts) > 3:
            rep = r
            break
        cands = cands.drop(index=r.name)
    if rep is None:
        w.skipped.append("Figs 4.2-4.4: no finished job has a time series "
                         "(output.timeseries was off?)")
        return
    row = rep.to_dict()
    who = _who(row) + " (median-force specimen)" if study.n_done > 1 else _who(row)
    t = ts["time_ms"].to_numpy(float)
    raw = ts["rod_force_N"].to_numpy(float)
    filt = _filtered(ts, row)
    ip = int(np.nanargmax(filt))
    t_c = _contact_time(ts, row)
    cutoff = row.get("config.analysis.filter_cutoff", row.get("filter_cutoff_kHz", np.nan))

    # Fig 4.2 raw vs filtered
    fig, ax = _figure()
    ax = ax[0, 0]
    ax.plot(t, filt / 1e3, color="#e8a39b", lw=3.2,
            label=f"filtered ({_fmt(float(cutoff))} kHz low-pass)" if np.isfinite(
                float(cutoff)) else "filtered")
    ax.plot(t, raw / 1e3, color="k", lw=0.6, label="unfiltered rod force")
    ax.plot([t[ip]], [filt[ip] / 1e3], "o", color="#c0392b", ms=5,
            label=f"fracture force {filt[ip] / 1e3:.3g} kN at {t[ip]:.3g} ms")
    ax.set_xlabel("Time (ms)")
    ax.set_ylabel("Force (kN)")
    ax.set_ylim(top=1.08 * max(np.nanmax(raw), np.nanmax(filt)) / 1e3)
    ax.legend(fontsize=8, frameon=False, loc="upper left")
    _title(fig, "Force-time history, raw and filtered", who)
    data = pd.DataFrame({"time_ms": t, "rod_force_kN": raw / 1e3,
                         "rod_force_filtered_kN": filt / 1e3})
    w.add(fig, data, "fig4.2_force_time_filtered", "Fig. 4.2",
          "Rod force against time, raw and filtered",
          f"Rod force of {who} before and after the zero-phase "
          f"low-pass filter; the fracture force is the peak of the filtered signal.")

    # Fig 4.3 force-deformation with the stiffness fit
    if "ball_y_mm" in ts:
        ic = int(np.searchsorted(t, t_c))
        ic = min(max(ic, 0), len(t) - 1)
        y = ts["ball_y_mm"].to_numpy(float)
        delta = np.where(np.arange(len(t)) >= ic, y[ic] - y, np.nan)
        lo, hi = map(float, flat_list(row.get("config.analysis.stiffness_range"),
                                      DEFAULTS["analysis"]["stiffness_range"]))
        fp = filt[ip]
        win = elastic_window(filt, ip, lo, hi)      # the window of the stiffness measure
        fig, ax = _figure()
        ax = ax[0, 0]
        end = len(t)
        after = np.flatnonzero(filt[ip:] < 0.1 * fp)
        if after.size:
            end = min(len(t), ip + int(after[0]) + 1)
        rng_idx = np.arange(ic, end)
        rng_idx = rng_idx[_thin(len(rng_idx), keep=[ip - ic])]
        ax.plot(delta[rng_idx], filt[rng_idx] / 1e3, color="#1f4e9c", lw=1.4,
                label="filtered force")
        fit = None
        k_fit = row.get(STIFF, np.nan)
        if win.size >= 3:
            fit = _linfit(delta[win], filt[win])
        if fit is not None:
            k, b, r2 = fit
            xs = np.linspace(max(0.0, -b / k) if k > 0 else 0.0, delta[ip], 20)
            ax.plot(xs, (k * xs + b) / 1e3, "--", color="#c0392b", lw=1.3,
                    label=f"straight-line fit, k = {k / 1e3:.3g} kN/mm (R² = {r2:.3f})")
            wshow = win[_thin(len(win), most=60)]
            ax.plot(delta[wshow], filt[wshow] / 1e3, "o", color="#c0392b", ms=2.5, mfc="none",
                    mew=0.7,
                    label=f"fitted window ({lo:g}–{hi:g} × peak force)")
        ax.plot([delta[ip]], [fp / 1e3], "o", color="k", ms=4,
                label=f"peak {fp / 1e3:.3g} kN at a deformation of {delta[ip]:.3g} mm")
        ax.set_xlabel("Deformation (mm)")
        ax.set_ylabel("Force (kN)")
        ax.set_xlim(left=0)
        ax.set_ylim(bottom=min(0, np.nanmin(filt[ic:end]) / 1e3 * 1.05))
        ax.legend(fontsize=8, frameon=False, loc="upper left")
        _title(fig, "Force-deformation curve and elastic stiffness", who)
        data = pd.DataFrame({"deformation_mm": delta[rng_idx],
                             "force_filtered_kN": filt[rng_idx] / 1e3,
                             "in_fit_window": np.isin(rng_idx, win)})
        cap = ("Filtered rod force against the ball displacement since first contact; the "
               "stiffness is the slope of the straight line fitted over the elastic part of "
               "the rising branch (Eq. 4.1).")
        if np.isfinite(k_fit):
            cap += f" The run's summary gives k = {k_fit / 1e3:.3g} kN/mm."
        w.add(fig, data, "fig4.3_force_deformation_stiffness", "Fig. 4.3",
              "Force against deformation with the stiffness fit", cap)

    # Fig 4.4 force, broken bonds, energies vs time, with the time zones
    panels = ["force"]
    bb = None
    if "broken_bonds_pct" in ts:
        bb = ts["broken_bonds_pct"].to_numpy(float)
    elif "intact_bonds" in ts and np.isfinite(row.get("n_bonds", np.nan)):
        nb = float(row["n_bonds"])
        bb = 100 * (nb - ts["intact_bonds"].to_numpy(float)) / nb
    if bb is not None:
        panels.append("bonds")
    en = {c: ts[c].to_numpy(float) for c in ("bond_energy_mJ", "kinetic_energy_mJ",
                                             "rotational_energy_mJ", "ball_work_mJ")
          if c in ts}
    if en:
        panels.append("energy")
    fig, axes = _figure(len(panels), 1, figsize=(6.4, 2.2 + 1.9 * len(panels)), sharex=True)
    axes = axes[:, 0]
    t_end_frac = _fracture_end(t, bb, ip, row)
    sel = _thin(len(t), keep=[ip])
    ts_, fs_ = t[sel], filt[sel]
    data = {"time_ms": ts_, "rod_force_filtered_kN": fs_ / 1e3}
    # zone A: the ball's free flight before the record starts is not integrated (its
    # path is known in closed form): no force, no broken bonds, no energy - drawn so
    t_a = t_c - max(0.1 * (t[ip] - t_c), t_c - t[0])
    ax = axes[0]
    for a in axes:
        a.plot([t_a, t[0]], [0.0, 0.0], color="0.45", lw=1.0, ls=(0, (2, 2)))
    ax.plot(ts_, fs_ / 1e3, color="#c0392b", lw=1.4)
    ax.set_ylabel("Force (kN)")
    j = 1
    if bb is not None:
        axes[j].plot(ts_, bb[sel], color="#1f4e9c", lw=1.4)
        axes[j].set_ylabel("Broken bonds (%)")
        data["broken_bonds_pct"] = bb[sel]
        j += 1
    if en:
        ax = axes[j]
        names = {"bond_energy_mJ": "bond strain energy", "kinetic_energy_mJ": "kinetic energy",
                 "rotational_energy_mJ": "rotational energy", "ball_work_mJ": "work by the ball"}
        cols = {"bond_energy_mJ": "#2e8b57", "kinetic_energy_mJ": "#e67e22",
                "rotational_energy_mJ": "#8e44ad", "ball_work_mJ": "0.4"}
        for c, v in en.items():
            ls = ":" if c == "ball_work_mJ" else "-"
            ax.plot(ts_, v[sel], ls, color=cols[c], lw=1.3, label=names[c])
            data[c] = v[sel]
        ax.set_ylabel("Energy (mJ)")
        ax.legend(fontsize=7.5, frameon=False, loc="upper left")
    axes[-1].set_xlabel("Time (ms)")
    bounds = [t_a, t_c, t[ip], t_end_frac if np.isfinite(t_end_frac) else np.nan, t[-1]]
    for ax in axes:
        for b in bounds[1:4]:
            if np.isfinite(b):
                ax.axvline(b, color="0.5", lw=0.7, ls="--")
    zones = [("A", bounds[0], bounds[1]), ("B", bounds[1], bounds[2]),
             ("C", bounds[2], bounds[3]), ("D", bounds[3], bounds[4])]
    span = t[-1] - t_a if len(t) > 1 else 1.0
    for zi, (zname, a, b) in enumerate(zones):
        if not (np.isfinite(a) and np.isfinite(b) and b > a):
            continue
        for ax in axes:
            if zi % 2 == 1:
                ax.axvspan(a, b, color="0.93", zorder=0, lw=0)
        # a narrow zone gets its letter at its left edge, inside the panel
        xm = (a + b) / 2 if (b - a) > 0.04 * span else b
        axes[0].text(xm, 0.97, zname, transform=axes[0].get_xaxis_transform(),
                     ha="center" if (b - a) > 0.04 * span else "left", va="top",
                     fontsize=9, fontweight="bold", color="0.3")
    _title(fig, "Force, broken bonds and energies during the impact", who)
    cap = ("Time zones: A before contact (dashed: the ball's free flight, not integrated, "
           "with no force, broken bond or energy), B from first contact to the force peak "
           "(damage), C from the peak until bonds stop breaking at the rate of the fracture "
           "(run.stop_rate_fraction of the peak rate per run.stop_rate_window), D after "
           f"(post-fracture). Contact at {t_c:.3g} ms, peak at {t[ip]:.3g} ms"
           + (f", fracture over at {t_end_frac:.3g} ms." if np.isfinite(t_end_frac) else "."))
    w.add(fig, pd.DataFrame(data), "fig4.4_force_bonds_energy_time", "Fig. 4.4",
          "Force, % broken bonds and energies against time", cap)


def _fracture_end(t, broken_pct, ip: int, row) -> float:
    """The end of zone C: the first time after the peak at which the bonds broken per
    stop-rule window are down to run.stop_rate_fraction of the most in any window (the
    adaptive stop's measure of 'the fracture is over'), NaN when they never are."""
    from ...analysis import breaking_rate

    if broken_pct is None or not np.isfinite(broken_pct).any() or np.nanmax(broken_pct) <= 0:
        return np.nan
    window = float(row.get("config.run.stop_rate_window", np.nan))
    frac = float(row.get("config.run.stop_rate_fraction", np.nan))
    window = window if np.isfinite(window) else DEFAULTS["run"]["stop_rate_window"]
    frac = frac if np.isfinite(frac) else DEFAULTS["run"]["stop_rate_fraction"]
    rate = breaking_rate(t, np.nan_to_num(broken_pct), window)
    after = np.flatnonzero((np.arange(len(t)) > ip) & (rate <= frac * np.nanmax(rate))
                           & (rate < np.maximum.accumulate(rate)))
    return float(t[after[0]]) if after.size else np.nan


def _picture_groups(study: Study, most: int = 6):
    """(label, representative row) per sweep point (the median-force run), at most `most`
    points spread over the sweep, for the 3D pictures."""
    done = study.done
    if done.empty:
        return []
    keys = [k for k, c in study.swept.items() if c in study.group_columns]
    if not keys:
        row = _representative(done)
        return [("", row)] if row is not None else []
    labels = _series(study, done, keys)
    groups = []
    for lab in _series_order(study, done, keys, labels):
        row = _representative(done[labels.to_numpy() == lab])
        if row is not None:
            groups.append((lab, row))
    if len(groups) > most:
        idx = np.unique(np.linspace(0, len(groups) - 1, most).round().astype(int))
        groups = [groups[i] for i in idx]
    return groups


def _panels(n: int):
    ncol = min(n, 3)
    nrow = (n + ncol - 1) // ncol
    fig, axes = _figure(nrow, ncol, figsize=(3.6 * ncol, 3.5 * nrow + 0.4),
                        subplot_kw={"projection": "3d"})
    flat = list(axes.flat)
    for ax in flat[n:]:
        ax.remove()       # (a hidden 3D axes breaks the constrained layout)
    return fig, flat[:n]


def fig_pictures(study: Study, w: _Writer):
    """3D pictures (silcsim.report.pictures): fragments and broken-bond locations of the
    representative run of each sweep point; the stress snapshots of the representative
    run when it stored some (output.snapshot_times)."""
    from .. import pictures as pic

    groups = [(lab, row, pic.read_final_state(row["out_dir"]))
              for lab, row in _picture_groups(study) if "out_dir" in row]
    groups = [g for g in groups if g[2] is not None]
    if not groups:
        w.skipped.append("3D pictures: no finished run has a final_state.npz with bonds "
                         "and radii (runs from silcsim before 0.1 / 2026-12)")
        return
    cracks = _first(study, CRACK_KEYS) is not None
    frac = float(groups[0][1].get("config.analysis.major_fragment_fraction",
                                  DEFAULTS["analysis"]["major_fragment_fraction"]))
    # fragments
    fig, axes = _panels(len(groups))
    rows = []
    for ax, (lab, row, st) in zip(axes, groups):
        n_major = pic.draw_fragments(ax, st, frac)
        ax.set_title(f"{lab + ': ' if lab else ''}{n_major} major fragment"
                     f"{'s' if n_major != 1 else ''}", fontsize=8)
        rows.append({"group": lab, "job_id": row.get("job_id"), "n_major_fragments": n_major,
                     "n_fragments": int(st["labels"].max() + 1) if len(st["labels"]) else 0})
    _title(fig, "Fragments at the end of the test")
    w.add(fig, pd.DataFrame(rows), "fragments_3d", "Figs 4.10, 7.11",
          "Fragments at the end of the test",
          "Final positions of the spheres of the median-force run of each sweep point, "
          f"coloured by fragment (fragments of at least {frac:g} of the specimen mass in "
          "distinct colours, the others grey).")
    # broken bonds
    fig, axes = _panels(len(groups))
    rows = []
    sc = None
    for ax, (lab, row, st) in zip(axes, groups):
        sc = pic.draw_broken_bonds(ax, st) or sc
        mid, t = pic.broken_bond_points(st)
        ax.set_title(f"{lab + ': ' if lab else ''}{len(mid)} broken bonds", fontsize=8)
        rows += [{"group": lab, "job_id": row.get("job_id"), "x_mm": m[0], "y_mm": m[1],
                  "z_mm": m[2], "time_after_contact_ms": tt} for m, tt in zip(mid, t)]
    if sc is not None:
        fig.colorbar(sc, ax=axes, shrink=0.6, label="broken at (ms after contact)")
    name, num = ("fig7.11_fracture_locations", "Fig. 7.11") if cracks else \
        ("fracture_locations_3d", "Figs A.2-A.6")
    _title(fig, "Where the bonds broke")
    w.add(fig, pd.DataFrame(rows), name, num, "Where the bonds broke",
          "Midpoints of the broken bonds on the initial specimen (faint), coloured by the "
          "time they broke after first contact.")
    # stress snapshots of the representative run
    lab, row, _ = groups[len(groups) // 2] if len(groups) > 1 else groups[0]
    snaps = pic.read_snapshots(row["out_dir"])[:6]
    if not snaps:
        w.skipped.append("Figs 4.5-4.9 (stress snapshots): no run stored snapshots (set "
                         "output.snapshot_times, e.g. [0.005 ms, 0.02 ms, 0.05 ms])")
        return
    vmax = max(float(np.nanpercentile(s["particle_von_mises_MPa"], 99)) for s in snaps)
    ncol = min(len(snaps), 3)
    nrow = (len(snaps) + ncol - 1) // ncol
    if len(snaps) == 4:
        ncol = nrow = 2
    fig, grid = _figure(nrow, ncol, figsize=(3.3 * ncol + 0.8, 3.2 * nrow + 0.5))
    axes = list(grid.flat)
    for ax in axes[len(snaps):]:
        ax.set_visible(False)
    axes = axes[:len(snaps)]
    normal = pic.section_axis(row.get("config.specimen.axis"))
    ball_r = float(row.get("config.ball.radius", np.nan))
    ball_at = _ball_heights(row)
    rows = []
    for ax, s in zip(axes, snaps):
        t = float(s["time_after_contact_ms"])
        step = int(s["step"]) if "step" in s else None
        sc = pic.draw_stress_section(ax, s, vmax, normal, ball_at(step),
                                     ball_r if np.isfinite(ball_r) else None)
        ax.set_title(f"{t:.3g} ms after contact", fontsize=8)
        vm = s["particle_von_mises_MPa"]
        rows.append({"job_id": row.get("job_id"), "time_after_contact_ms": t,
                     "von_mises_median_MPa": float(np.median(vm)),
                     "von_mises_p99_MPa": float(np.nanpercentile(vm, 99)),
                     "broken_bonds": int(np.sum(~s["alive"].astype(bool)))})
    fig.colorbar(sc, ax=axes, shrink=0.6, label="von Mises stress (MPa), Eq. 4.6")
    _title(fig, "Stress in the specimen during the impact")
    w.add(fig, pd.DataFrame(rows), "fig4.5-4.9_stress_snapshots", "Figs 4.5-4.9",
          "Stress in the specimen during the impact",
          "A section through the impact point, across the specimen: each sphere the "
          "mid-plane cuts is drawn as its cut disc, coloured by the von Mises stress of its "
          "voxel (Eq. 4.6, up to 100 spheres per voxel); the ball above, the rod below; "
          f"the stored snapshot times of {_who(row)}.")


def _ball_heights(row):
    """step -> the ball centre's height then (the run's time series), or None."""
    from pathlib import Path

    p = Path(str(row.get("out_dir", ""))) / "timeseries.parquet"
    try:
        ts = pd.read_parquet(p, columns=["step", "ball_y_mm"])
    except (OSError, ValueError, KeyError):
        return lambda step: None
    steps, ys = ts["step"].to_numpy(), ts["ball_y_mm"].to_numpy(float)

    def at(step):
        if step is None or not len(steps):
            return None
        k = int(np.clip(np.searchsorted(steps, step), 0, len(steps) - 1))
        return float(ys[k])
    return at


