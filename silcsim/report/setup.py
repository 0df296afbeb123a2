"""What produced a study's numbers: the set-up section of the report and the metadata
of stats.parquet (specimen, resolution, spheres and bonds per job, material, ball or
platens, stop rule, calibration, the silcsim version and commit, dates).

    rows = setup_rows(study, calibration=None)    # [(label, text), ...]
"""
from __future__ import annotations

import json
import time

import numpy as np
import pandas as pd


def _vals(df: pd.DataFrame, col: str) -> list:
    if col not in df.columns:
        return []
    v = df[col].dropna()
    return sorted(v.unique().tolist(), key=str) if len(v) else []


def _num(x, digits: int = 4) -> str:
    return f"{float(x):.{digits}g}"


def _span(df: pd.DataFrame, col: str, unit: str = "", digits: int = 4, scale: float = 1.0,
          integer: bool = False) -> str | None:
    """One value, or min-max, of a numeric column (None when absent)."""
    if col not in df.columns:
        return None
    v = pd.to_numeric(df[col], errors="coerce").dropna() * scale
    if v.empty:
        return None
    fmt = (lambda x: f"{int(round(x)):,}") if integer else (lambda x: _num(x, digits))
    lo, hi = float(v.min()), float(v.max())
    text = fmt(lo) if np.isclose(lo, hi, rtol=1e-9, atol=0) else f"{fmt(lo)}-{fmt(hi)}"
    return f"{text} {unit}".rstrip()


def _text(df: pd.DataFrame, col: str) -> str | None:
    v = _vals(df, col)
    return ", ".join(str(x) for x in v) if v else None


def setup_rows(study, calibration=None) -> list[tuple[str, str]]:
    """(label, value) rows describing the finished runs of `study`."""
    d = study.done
    if d is None or d.empty:
        return []
    c = "config."
    rows: list[tuple[str, str | None]] = []
    exp = _text(d, c + "experiment") or "silc"
    rows.append(("Experiment", exp))
    geo = _text(d, c + "specimen.from_geo")
    shape = _text(d, c + "specimen.shape")
    if geo:
        rows.append(("Specimen", f"ESyS .geo file(s): {geo}"))
    else:
        size = []
        for key, name in (("diameter", "diameter"), ("length", "length")):
            s = _span(d, f"{c}specimen.{key}", "mm")
            if s and shape in ("cylinder", "sphere") and not (key == "length"
                                                             and shape == "sphere"):
                size.append(f"{name} {s}")
        box = _text(d, c + "specimen.size")
        if box and shape == "box":
            size.append(f"edges {box} mm")
        axis = _text(d, c + "specimen.axis") if shape == "cylinder" else None
        rows.append(("Specimen", f"{shape or '?'}" + (f", {', '.join(size)}" if size else "")
                     + (f", axis {axis}" if axis else "")))
        rows.append(("Resolution Rmax/L", _span(d, c + "specimen.resolution")))
    rows.append(("Sphere radii (nominal)",
                 " / ".join(x for x in (_span(d, "nominal_r_min_mm", "mm"),
                                        _span(d, "nominal_r_max_mm", "mm")) if x)
                 + " (Rmin / Rmax)" if "nominal_r_max_mm" in d else None))
    rows.append(("Spheres per job", _span(d, "n_particles", integer=True)))
    rows.append(("Bonds per job", _span(d, "n_bonds", integer=True)))
    cracks = _span(d, c + "specimen.cracks.count", integer=True)
    if cracks and cracks != "0":
        rows.append(("Pre-existing cracks", cracks))
    grade = _span(d, c + "specimen.phases.grade")
    if grade and grade != "0":
        rows.append(("Weak-phase grade", grade))
    mat = [x for x in (
        ("Yb " + _span(d, c + "material.youngs_modulus", "GPa", scale=1e-3))
        if c + "material.youngs_modulus" in d else None,
        ("Cb " + _span(d, c + "material.cohesion", "MPa")) if c + "material.cohesion" in d
        else None,
        ("nu_b " + _span(d, c + "material.poisson_ratio"))
        if c + "material.poisson_ratio" in d else None,
        ("tan angle " + _span(d, c + "material.tan_angle")) if c + "material.tan_angle" in d
        else None,
        ("friction " + _span(d, c + "material.friction")) if c + "material.friction" in d
        else None,
        ("density " + _span(d, c + "material.density", "g/mm^3"))
        if c + "material.density" in d else None) if x]
    rows.append(("Material (beam parameters)", ", ".join(mat) or None))
    if exp == "silc" or exp.startswith("silc"):
        mode = _text(d, c + "ball.mode")
        ball = [f"{mode or '?'} ball"]
        for col, label, unit, scale in ((c + "ball.radius", "radius", "mm", 1.0),
                                        ("impact_speed_m_per_s", "impact speed", "m/s", 1.0),
                                        (c + "ball.mass", "mass", "g", 1.0)):
            if col == c + "ball.mass" and mode == "kinematic":
                continue
            s = _span(d, col, unit, scale=scale)
            if s:
                ball.append(f"{label} {s}")
        impacts = _span(d, c + "ball.impacts", integer=True)
        if impacts and impacts != "1":
            ball.append(f"up to {impacts} impacts")
        rows.append(("Ball", ", ".join(ball)))
    elif exp in ("drop_weight", "target_impact"):
        if exp == "drop_weight":
            shape = _text(d, c + "ball.shape") or "sphere"
            weight = [("flat-faced weight, face radius " if shape == "flat" else
                       "spherical weight, radius ") + (_span(d, c + "ball.radius", "mm")
                                                       or "?")]
            for col, label, unit in ((c + "ball.mass", "mass", "g"),
                                     ("impact_speed_m_per_s", "impact speed", "m/s"),
                                     ("specific_input_energy_kWh_per_t", "Ecs", "kWh/t")):
                sp = _span(d, col, unit)
                if sp:
                    weight.append(f"{label} {sp}")
            rows.append(("Drop weight", ", ".join(weight)))
        else:
            thrown = [f"speed {_span(d, c + 'target.speed', 'm/s') or '?'}"]
            spin = _span(d, c + "target.spin", "rad/ms")
            if spin and spin != "0 rad/ms":
                thrown.append(f"spin {spin}")
            rows.append(("Thrown at the target", ", ".join(thrown)))
        rows.append(("Anvil / target plate", ", ".join(x for x in (
            "normal k = " + (_span(d, c + "anvil.stiffness_factor") or "?") + " x Yb x pi x r",
            ("friction " + _span(d, c + "anvil.friction"))
            if _span(d, c + "anvil.friction") else "friction as the material's") if x)))
    else:
        rows.append(("Platens", " ".join(x for x in (
            "speed", _span(d, c + "platens.speed", "m/s") or "?") if x)))
    stop = _text(d, c + "run.stop")
    if stop == "adaptive" and exp in ("drop_weight", "target_impact"):
        rule = (f"adaptive: bonds no longer break (at most {_span(d, c + 'run.stop_rate_fraction')}"
                f" x the peak rate over {_span(d, c + 'run.stop_rate_window', 'ms')}) and "
                + ("the weight rebounded clear or came to rest" if exp == "drop_weight" else
                   "nothing touched the plate for "
                   + (_span(d, c + "run.stop_quiet_time", "ms") or "?")))
    elif stop == "adaptive":
        rule = (f"adaptive: rod force below {_span(d, c + 'run.stop_force_fraction')} x peak "
                f"and breaking rate at most {_span(d, c + 'run.stop_rate_fraction')} x its "
                f"peak over {_span(d, c + 'run.stop_rate_window', 'ms')}")
    else:
        rule = f"fixed: {_span(d, c + 'run.duration', 'ms')} after contact"
    reasons = d["stop_reason"].value_counts().to_dict() if "stop_reason" in d else {}
    if reasons:
        rule += "; stopped by " + ", ".join(f"{k} ({v})" for k, v in reasons.items())
    after = _span(d, "stop_time_after_peak_ms", "ms after the peak")
    if after:
        rule += f"; {after}"
    rows.append(("Stop rule", rule))
    rows.append(("Time step", _span(d, "dt_ms", "ms")))
    macro = _text(d, c + "material.macro.youngs_modulus")
    cal = getattr(calibration, "source", None)
    rows.append(("Calibration", (f"beam values from macroscopic properties "
                                 f"(material.macro: Y {macro} MPa)" if macro else
                                 "beam values as configured")
                 + (f"; figure axes: {cal}" if cal else
                    "; figure axes: thesis Table 3.3")))
    ver = _text(d, "silcsim_version")
    commit = _text(d, "silcsim_commit")
    rows.append(("silcsim", (ver or "?") + (f" (commit {commit})" if commit else "")
                 + (f", numba {_text(d, 'numba_version')}" if "numba_version" in d else "")))
    rows.append(("Report written", time.strftime("%Y-%m-%d %H:%M")))
    return [(k, v) for k, v in rows if v]


def setup_metadata(study, calibration=None) -> dict[bytes, bytes]:
    """The set-up as Parquet key-value metadata (b"silcsim.setup": JSON of the rows)."""
    return {b"silcsim.setup": json.dumps(dict(setup_rows(study, calibration))).encode()}
