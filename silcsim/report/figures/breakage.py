"""Comminution breakage parameters (docs/breakage.md): the JK t10-Ecs fit, Tavares's
E50(d) and breakage probability, the liberation spectrum per grade, repeated impacts.
The fits are the ones in stats.parquet (report.aggregate.add_breakage_fits); the figures
draw them and the runs they come from."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ...analysis.breakage import breakage_probability, e50_size, jk_t10
from ..aggregate import (
    ENERGY_MEASURE,
    INPUT_ENERGY,
    SIZE_KEYS,
    Study,
    _is_key,
    liberation_by_group,
    tavares_sizes,
)
from .base import MARKERS, _colors, _figure, _legend, _title, _Writer


def _size_class_columns(study: Study) -> list:
    from ..aggregate import ENERGY_KEYS

    return [c for c in study.group_columns if not _is_key(c, ENERGY_KEYS)]


def _class_label(cols: list, key: tuple) -> str:
    if not cols:
        return "all specimens"
    def one(c, v):
        name = c.split(".")[-1]
        if not isinstance(v, (int, float, np.number)):
            return f"{name} {v}"
        if c.endswith("phases.grade"):      # a fraction in the tables, % in the figures
            return f"grade {100 * float(v):g} %"
        return f"{name} {v:g}"
    return ", ".join(one(c, v) for c, v in zip(cols, key))


def _size_classes(study: Study, done: pd.DataFrame):
    """(size-class columns, [(key tuple, rows)]) of `done`: one class without columns."""
    cols = _size_class_columns(study)
    if not cols:
        return cols, [((), done)]
    return cols, [(k if isinstance(k, tuple) else (k,), g)
                  for k, g in done.groupby(cols, dropna=False, sort=True)]


def _class_figure(study: Study, done: pd.DataFrame):
    """The set-up of a figure with one colour per size class: (size-class columns,
    classes, figure, its axes, colours)."""
    cols, classes = _size_classes(study, done)
    fig, ax = _figure()
    return cols, classes, fig, ax[0, 0], _colors(len(classes), ordered=True)


def _class_stats(st: pd.DataFrame, cols: list, key: tuple):
    """The stats row of a size class (its fits), or None."""
    for col, v in zip(cols, key):
        st = st[st[col] == v]
    return st.iloc[0] if len(st) else None


def _pm(v, se, fmt="{:.3g}") -> str:
    if not np.isfinite(v):
        return "n/a"
    return fmt.format(v) + (f" ± {fmt.format(se)}" if np.isfinite(se) else "")


def has_jk(study: Study) -> bool:
    return "jk_A_pct" in study.stats and bool(np.isfinite(study.stats["jk_A_pct"]).any()) \
        and {"t10_pct", INPUT_ENERGY} <= set(study.done)


def fig_jk(study: Study, w: _Writer):
    """t10 against the specific input energy, one colour per size class, with the JK fit
    t10 = A (1 - exp(-b Ecs)) of that class."""
    cols, classes, fig, ax, colors = _class_figure(study, study.done)
    st = study.stats
    rows = []
    for i, (key, g) in enumerate(classes):
        c = colors[i % len(colors)]
        x = pd.to_numeric(g[INPUT_ENERGY], errors="coerce").to_numpy(float)
        y = pd.to_numeric(g["t10_pct"], errors="coerce").to_numpy(float)
        res = g["t10_resolved"].astype(bool).to_numpy() if "t10_resolved" in g \
            else np.ones(len(g), bool)
        m = MARKERS[i % len(MARKERS)]
        ax.plot(x[res], y[res], ls="none", marker=m, ms=5, color=c, alpha=0.8)
        if (~res).any():
            ax.plot(x[~res], y[~res], ls="none", marker=m, ms=5, mfc="none", color=c,
                    alpha=0.8)
        srow = _class_stats(st, cols, key)
        label = _class_label(cols, key)
        if srow is not None and np.isfinite(srow.get("jk_A_pct", np.nan)):
            A, b = float(srow["jk_A_pct"]), float(srow["jk_b_t_per_kWh"])
            xs = np.linspace(0.0, np.nanmax(x) * 1.1, 200)
            ax.plot(xs, jk_t10(xs, A, b), color=c, lw=1.5)
            label += (f": A = {_pm(A, srow['jk_A_pct_se'])} %, b = "
                      f"{_pm(b, srow['jk_b_t_per_kWh_se'])} t/kWh, A·b = "
                      f"{_pm(srow['jk_Ab'], srow['jk_Ab_se'])}")
        ax.plot([], [], marker=m, color=c, ls="-", label=label)
        for xi, yi, ri, j in zip(x, y, res, g["job_id"]):
            rows.append({"size_class": _class_label(cols, key), "ecs_kWh_per_t": xi,
                         "t10_pct": yi, "t10_resolved": bool(ri), "job_id": j})
    ax.set_xlabel("specific input energy Ecs (kWh/t)")
    ax.set_ylabel("t10 (% passing 1/10 of the initial size)")
    ax.set_xlim(left=0)
    ax.set_ylim(bottom=0)
    _legend(ax, len(classes))
    _title(fig, "t10 against specific input energy, with the JK fit")
    w.add(fig, pd.DataFrame(rows), "breakage_t10_vs_energy", "",
          "t10 against specific input energy (JK drop-weight model)",
          "Every specimen's t10 (hollow: its sieve is finer than the largest sphere, so t10 "
          "is not resolved) against the ball's kinetic energy per specimen mass, and the "
          "least-squares fit t10 = A (1 - exp(-b Ecs)) per size class; ± one standard "
          "error.")


def has_tavares(study: Study) -> bool:
    sizes = [c for c in study.group_columns if _is_key(c, SIZE_KEYS)]
    return bool(sizes) and {"initial_size_mm", ENERGY_MEASURE} <= set(study.done)


def fig_tavares(study: Study, w: _Writer):
    """E50 against size with the fit E50(d) = Einf (1 + (d0/d)^phi), and the breakage
    probability per size (the fitted log-normal distributions over the measured
    cumulative distributions)."""
    done = study.done
    sizes = [c for c in study.group_columns if _is_key(c, SIZE_KEYS)]
    per = tavares_sizes(done, sizes)
    fig, axes = _figure(1, 2, figsize=(11.0, 4.4))
    a1, a2 = axes[0, 0], axes[0, 1]
    a1.errorbar(per["size_mm"], per["E50_J_per_kg"], yerr=per["E50_J_per_kg_se"], marker="o",
                ls="none", capsize=3, color="#1f4e9c", label="E50 per size (± SE)")
    st = study.stats
    txt = "E50(d) fit: needs 4 sizes or more"
    if "tavares_Einf_J_per_kg" in st and np.isfinite(st["tavares_Einf_J_per_kg"].iloc[0]):
        r = st.iloc[0]
        ds = np.linspace(per["size_mm"].min() * 0.8, per["size_mm"].max() * 1.2, 200)
        a1.plot(ds, e50_size(ds, r["tavares_Einf_J_per_kg"], r["tavares_d0_mm"],
                             r["tavares_phi"]), color="#c0392b", lw=1.5,
                label="Einf (1 + (d0/d)^phi)")
        txt = (f"Einf = {_pm(r['tavares_Einf_J_per_kg'], r['tavares_Einf_J_per_kg_se'])} "
               f"J/kg, d0 = {_pm(r['tavares_d0_mm'], r['tavares_d0_mm_se'])} mm, phi = "
               f"{_pm(r['tavares_phi'], r['tavares_phi_se'])}")
    a1.set_xlabel("specimen size d (equivalent diameter, mm)")
    a1.set_ylabel("median specific fracture energy E50 (J/kg)")
    a1.set_title(txt, fontsize=8)
    _legend(a1, 2)
    colors = _colors(len(per), ordered=True)
    rows = []
    for i, (_, r) in enumerate(per.iterrows()):
        sel = np.ones(len(done), bool)
        for c in sizes:
            sel &= (done[c] == r[c]).to_numpy()
        e = np.sort(pd.to_numeric(done.loc[sel, ENERGY_MEASURE], errors="coerce").dropna()
                    .to_numpy(float))
        e = e[e > 0]
        c = colors[i % len(colors)]
        if len(e):
            a2.plot(e, (np.arange(1, len(e) + 1) - 0.5) / len(e), ls="none", marker="o",
                    ms=4, color=c)
        if np.isfinite(r["lognormal_sigma"]) and r["lognormal_sigma"] > 0:
            xs = np.geomspace(max(e.min() * 0.5, 1e-6), e.max() * 2.0, 200) if len(e) else []
            a2.plot(xs, breakage_probability(xs, r["E50_J_per_kg"], r["lognormal_sigma"]),
                    color=c, lw=1.3, label=f"d = {r['size_mm']:.3g} mm")
        rows.append({"size_mm": r["size_mm"], "E50_J_per_kg": r["E50_J_per_kg"],
                     "E50_J_per_kg_se": r["E50_J_per_kg_se"],
                     "lognormal_sigma": r["lognormal_sigma"], "n": r["n"]})
    a2.set_xscale("log")
    a2.set_xlabel("specific energy E (J/kg)")
    a2.set_ylabel("breakage probability P(E)")
    _legend(a2, len(per))
    _title(fig, "Tavares's breakage model: E50 against size, breakage probability")
    w.add(fig, pd.DataFrame(rows), "breakage_e50_vs_size", "",
          "Median specific fracture energy against size; breakage probability",
          "Left: per size, the median E50 of the log-normal fit of the specific fracture "
          "energies (± SE) and the fit E50(d) = Einf (1 + (d0/d)^phi). Right: per size, "
          "the fraction of specimens broken below a specific energy (dots) and the fitted "
          "log-normal breakage probability.")


def _some_run_wrote(study: Study, name: str) -> bool:
    d = study.done
    return "out_dir" in d and any((Path(str(p)) / name).is_file()
                                  for p in d["out_dir"].head(50))


def has_liberation(study: Study) -> bool:
    from ...layout import LIBERATION

    return _some_run_wrote(study, LIBERATION)


def fig_liberation(study: Study, w: _Writer):
    """The liberation spectrum (mass per class of weak-phase content) per sweep point."""
    lib = liberation_by_group(study)
    keys = [c for c in study.group_columns if c in lib.columns]
    fig, axes = _figure(1, 2, figsize=(11.0, 4.4))
    groups = [((), lib)] if not keys else list(lib.groupby(keys, sort=True, dropna=False))
    colors = _colors(len(groups), ordered=True)
    width = 0.8 / max(len(groups), 1)
    classes = list(dict.fromkeys(lib["weak_content_class_pct"]))
    xs = np.arange(len(classes))
    for i, (key, g) in enumerate(groups):
        g = g.set_index("weak_content_class_pct").reindex(classes)
        key = key if isinstance(key, tuple) else (key,)
        label = _class_label(keys, key)
        for ax, col in ((axes[0, 0], "mass_pct"), (axes[0, 1], "weak_phase_mass_pct")):
            ax.bar(xs + (i - (len(groups) - 1) / 2) * width, g[col].to_numpy(float), width,
                   color=colors[i % len(colors)], label=label)
    for ax, lab in ((axes[0, 0], "mass of fragments (%)"),
                    (axes[0, 1], "of the weak phase's mass (%)")):
        ax.set_xticks(xs, classes, rotation=45, fontsize=7)
        ax.set_xlabel("weak-phase content of the fragment (volume %)")
        ax.set_ylabel(lab)
        _legend(ax, len(groups))
    _title(fig, "Liberation spectrum")
    w.add(fig, lib, "breakage_liberation_spectrum", "",
          "Liberation spectrum per sweep point",
          "Left: the mass share of the fragments in each class of weak-phase content "
          "(0: strong phase liberated, 100: weak phase liberated). Right: where the weak "
          "phase ends up. A fragment of one sphere is always liberated, so at coarse "
          "resolutions the end classes are inflated by single spheres.")


def has_impacts(study: Study) -> bool:
    from ...layout import IMPACTS

    return _some_run_wrote(study, IMPACTS)


def fig_impacts(study: Study, w: _Writer, most: int = 12):
    """Repeated impacts: cumulative broken bonds and stiffness (relative to the first
    impact) against the impact number, one line per specimen."""
    from ...layout import IMPACTS

    done = study.done
    fig, axes = _figure(1, 2, figsize=(11.0, 4.4))
    parts = []
    for p in done["out_dir"]:
        f = Path(str(p)) / IMPACTS
        if f.is_file():
            parts.append(pd.read_parquet(f))
        if len(parts) >= most:
            break
    colors = _colors(len(parts), ordered=False)
    for i, imp in enumerate(parts):
        c = colors[i % len(colors)]
        n = imp["impact"].to_numpy()
        axes[0, 0].plot(n, imp["broken_bonds_pct"], marker="o", ms=3, color=c)
        k = imp["stiffness_N_per_mm"].to_numpy(float)
        axes[0, 1].plot(n, k / k[0], marker="o", ms=3, color=c)
        br = imp["broken"].to_numpy(bool)
        if br.any():
            axes[0, 0].plot(n[br], imp["broken_bonds_pct"].to_numpy()[br], marker="X",
                            ms=9, color=c, ls="none")
    axes[0, 0].set_ylabel("broken bonds (%)")
    axes[0, 1].set_ylabel("stiffness / stiffness of the first impact")
    for ax in axes.flat:
        ax.set_xlabel("impact number")
    _title(fig, "Damage accumulation over repeated impacts")
    data = pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()
    w.add(fig, data, "breakage_repeated_impacts", "8.4.2 (recommended)",
          "Damage accumulation over repeated impacts",
          "Per specimen (up to 12): the share of bonds broken after each impact and the "
          "stiffness of each impact's loading branch relative to the first; a cross marks "
          "the impact that broke the specimen (largest fragment below "
          "analysis.broken_mass_fraction).")


T_NS = (2, 4, 10, 25, 50, 75)


def has_sieve(study: Study) -> bool:
    return "t10_pct" in study.done and bool(
        pd.to_numeric(study.done["t10_pct"], errors="coerce").notna().any())


def fig_sieve(study: Study, w: _Writer):
    """The size distribution a comminution engineer looks at first: cumulative % passing
    against sieve size (log) of the median-force run of each sweep point, its t10 point
    marked; beside it the t-family (t2 ... t75 against t10) of every run."""
    from .base import _log_ticks, read_sieve
    from .ch4_single import _picture_groups

    groups = _picture_groups(study)
    fig, axes = _figure(1, 2, figsize=(9.6, 4.0))
    ax, axt = axes[0, 0], axes[0, 1]
    colors = _colors(max(len(groups), 1))
    rows, drawn = [], 0
    for i, (lab, row) in enumerate(groups):
        sv = read_sieve(row.get("out_dir", "")) if "out_dir" in row else None
        if sv is None or not {"sieve_mm", "pct_passing"} <= set(sv.columns):
            continue
        sv = sv.sort_values("sieve_mm")
        x, y = sv["sieve_mm"].to_numpy(float), sv["pct_passing"].to_numpy(float)
        c = colors[i % len(colors)]
        ax.plot(x, y, marker=MARKERS[i % len(MARKERS)], ms=2.5, lw=1.2, color=c,
                label=lab or "median-force specimen")
        s10, t10 = float(row.get("t10_sieve_mm", np.nan)), float(row.get("t10_pct", np.nan))
        if np.isfinite(s10) and np.isfinite(t10):
            ax.plot([s10], [t10], "s", ms=7, mfc="none", mec=c, mew=1.6)
        drawn += 1
        rows += [{"group": lab, "job_id": row.get("job_id"), "sieve_mm": a,
                  "pct_passing": b} for a, b in zip(x, y)]
    if not drawn:
        w.skipped.append("sieve curve: no sieve.parquet in the representative runs")
        return
    d0 = pd.to_numeric(study.done.get("initial_size_mm"), errors="coerce").median()
    if np.isfinite(d0):
        ax.axvline(d0 / 10, color="0.5", lw=0.8, ls=":")
        ax.text(d0 / 10, 101, " d0/10 (t10)", fontsize=7, color="0.4", va="bottom")
    pos = [r["sieve_mm"] for r in rows if r["pct_passing"] > 0]
    full = [r["sieve_mm"] for r in rows if r["pct_passing"] >= 99.999]
    lo = min(pos) / 1.5 if pos else 0.1
    hi = (min(full) * 1.5) if full else max(r["sieve_mm"] for r in rows)
    ax.set_xscale("log")
    ax.set_xlim(lo, max(hi, d0 if np.isfinite(d0) else hi))
    _log_ticks(ax)
    ax.set_ylim(0, 105)
    ax.set_xlabel("Sieve aperture (mm)")
    ax.set_ylabel("Cumulative passing (% of mass)")
    _legend(ax, drawn)
    # the t-family of every run
    d = study.done
    t10 = pd.to_numeric(d["t10_pct"], errors="coerce").to_numpy(float)
    markers = iter(MARKERS)
    for k, n in enumerate(T_NS):
        col = f"t{n}_pct"
        if n == 10 or col not in d:
            continue
        tn = pd.to_numeric(d[col], errors="coerce").to_numpy(float)
        ok = np.isfinite(t10) & np.isfinite(tn)
        if not ok.any():
            continue
        res = d[f"t{n}_resolved"].astype(bool).to_numpy() if f"t{n}_resolved" in d \
            else np.ones(len(d), bool)
        c = _colors(len(T_NS))[k]
        m = next(markers)
        axt.plot(t10[ok & res], tn[ok & res], m, ms=4, color=c, label=f"t{n}")
        axt.plot(t10[ok & ~res], tn[ok & ~res], m, ms=4, mfc="none", color=c)
        for jid, a, b, rr in zip(d.get("job_id", [None] * len(d)), t10, tn, res):
            if np.isfinite(a) and np.isfinite(b):
                rows.append({"group": "t-family", "job_id": jid, "n": n, "t10_pct": a,
                             "tn_pct": b, "resolved": bool(rr)})
    axt.plot([0, 100], [0, 100], color="0.6", lw=0.7, ls="--")
    axt.set_xlim(0, max(5.0, float(np.nanmax(t10)) * 1.3) if np.isfinite(t10).any() else 100)
    axt.set_ylim(0, 100)
    axt.set_xlabel("t10 (%)")
    axt.set_ylabel("tn (% passing 1/n of the initial size)")
    axt.legend(fontsize=7, frameon=False, loc="upper left", ncol=2)
    _title(fig, "Fragment size distribution and the t-family")
    w.add(fig, pd.DataFrame(rows), "sieve_curve_t_family", "Fig. 7.10",
          "Fragment size distribution (sieve curve) and the t-family",
          "Left: cumulative mass passing the thesis sieve series (fragments by equivalent "
          "diameter) for the median-force run of each sweep point; the square marks t10, "
          "the share passing a tenth of the specimen's equivalent diameter d0. Right: "
          "t2, t4, t25, t50, t75 against t10 of every run (hollow: sieve finer than the "
          "largest sphere, so a lower bound set by the packing).")


def has_vogel_peukert(study: Study) -> bool:
    return "vp_f_mat_kg_per_J_m" in study.stats and bool(
        np.isfinite(study.stats["vp_f_mat_kg_per_J_m"]).any())


def fig_vogel_peukert(study: Study, w: _Writer):
    """Target impacts: the share of specimens broken per impact energy, one colour per size
    class, with Vogel & Peukert's fit S = 1 - exp(-fMat x (W - Wmin)) of that class."""
    from ...analysis.breakage import J_PER_KG_PER_KWH_PER_T, vogel_peukert_probability
    from ..aggregate import broken_flags

    cols, classes, fig, ax, colors = _class_figure(
        study, study.done[study.done["experiment"] == "target_impact"])
    st = study.stats
    rows = []
    for i, (key, g) in enumerate(classes):
        c = colors[i % len(colors)]
        W = pd.to_numeric(g[INPUT_ENERGY], errors="coerce").to_numpy(float) \
            * J_PER_KG_PER_KWH_PER_T
        br = broken_flags(g)
        levels = np.unique(W)
        share = np.array([br[W == e].mean() for e in levels])
        m = MARKERS[i % len(MARKERS)]
        label = _class_label(cols, key)
        srow = _class_stats(st, cols, key)
        if srow is not None and np.isfinite(srow.get("vp_f_mat_kg_per_J_m", np.nan)):
            f, wm = float(srow["vp_f_mat_kg_per_J_m"]), float(srow["vp_W_min_J_per_kg"])
            size = float(pd.to_numeric(g["initial_size_mm"]).mean())
            xs = np.geomspace(levels.min() * 0.8, levels.max() * 1.25, 400)
            ax.plot(xs, vogel_peukert_probability(xs, size, f, wm), color=c, lw=1.5)
            label += (f": fMat = {_pm(f, srow['vp_f_mat_kg_per_J_m_se'])} kg/(J m), "
                      f"Wm,min = {_pm(wm, srow['vp_W_min_J_per_kg_se'])} J/kg")
        ax.plot(levels, share, ls="none", marker=m, ms=6, color=c)
        ax.plot([], [], marker=m, color=c, ls="-", label=label)
        for e, s_, n in zip(levels, share, [int((W == e).sum()) for e in levels]):
            rows.append({"size_class": _class_label(cols, key), "W_J_per_kg": e,
                         "broken_share": s_, "n": n})
    ax.set_xlabel("specific kinetic energy Wm,kin (J/kg)")
    ax.set_ylabel("breakage probability S")
    ax.set_xscale("log")
    ax.set_ylim(-0.02, 1.02)
    _legend(ax, len(classes))
    _title(fig, "Breakage probability against impact energy, with the Vogel-Peukert fit")
    w.add(fig, pd.DataFrame(rows), "breakage_probability_vogel_peukert", "",
          "Breakage probability against impact energy (Vogel & Peukert)",
          "The share of specimens broken (largest fragment below "
          "analysis.broken_mass_fraction of the mass) at each impact speed of the target "
          "test, and the maximum-likelihood fit S = 1 - exp(-fMat x (Wm,kin - Wm,min)) over "
          "the individual specimens per size class; ± one standard error.")
