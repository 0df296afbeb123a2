"""The thesis's figures from a campaign's results table (matplotlib, Agg, no pyplot).

    from silcsim.report import load_study
    from silcsim.report.figures import make_figures
    figs = make_figures(load_study("results/demo"), "results/demo/report")

Which figures are drawn follows from what the campaign swept (``select_studies``):

==============  ======================================  ================================
study           when                                    figures
==============  ======================================  ================================
single run      any finished SILC job with a time       Fig 4.2 (raw and filtered force),
                series (its median-force job)           4.3 (force-deformation, stiffness
                                                        fit), 4.4 (force, broken bonds,
                                                        energies vs time)
resolution      specimen.resolution or r_max swept      5.2, 5.3, 5.4
size            specimen.length / diameter / size       5.5, 5.6, 5.7
UCS x Y         a strength key (material.cohesion or    5.8-5.16 (vs UCS per Y, vs Y per
                material.macro.ucs) and a modulus key   UCS, surfaces), 5.17
cracks          specimen.cracks.count                   7.2, 7.3, 7.4, 7.5-7.9, 7.10
grade           specimen.phases.grade                   7.15, 7.16
experiments     measured CSV rows match the DEM shape   6.4 / 8.2 (by size), 8.3 (parity,
                and diameter (within 5 %)               R^2 about y = x)
calibration     experiment ucs or tension               3.11 (ratios with fitted curves)
other sweeps    any other swept key                     sweep_<key>: force, stiffness,
                                                        specific energy vs that key
energy          any group with >= 3 finished jobs       energy_cdf (if no 5.3/5.7/5.17)
sieve           every SILC study with t-values          sieve_curve_t_family (7.10 form)
jk              runs with t10 and Ecs, an energy key    breakage_t10_vs_energy (JK fit)
                (ball.drop_height/speed/mass) swept
tavares         a size key swept                        breakage_e50_vs_size
liberation      two-phase runs (liberation.parquet)     breakage_liberation_spectrum
impacts         repeated-impact runs (impacts.parquet)  breakage_repeated_impacts
==============  ======================================  ================================

Every figure is saved as <name>.<fmt> and as <name>.csv, the numbers it plots. Forces
are shown in kN, stiffness in kN/mm, specific energy in J/kg, times in ms, as the thesis
reports them; error bars are ± one standard deviation.

Measured values (``read_experiments``) come from a CSV with the columns
``series`` (label, e.g. "vertically printed cylinder"), ``shape`` (cylinder | sphere |
box | mesh, compared with specimen.shape), ``diameter_mm``, ``fracture_force_kN`` (or
``fracture_force_N``), and optionally ``sd_kN``, ``n_tests``, ``drop_height_mm``,
``source``. silcsim/report/experiments/ ships the numbers the thesis states.
"""
from __future__ import annotations

from pathlib import Path

import pandas as pd

from ..aggregate import Study
from .base import (  # noqa: F401 - the public names, re-exported
    DEFAULT_EXPERIMENTS,
    FigureInfo,
    _energy_cdf,
    _Writer,
    match_experiments,
    read_experiments,
    select_studies,
)
from .breakage import (
    fig_impacts,
    fig_jk,
    fig_liberation,
    fig_sieve,
    fig_tavares,
    fig_vogel_peukert,
)
from .ch3_calibration import fig_calibration
from .ch4_single import fig_pictures, fig_single
from .ch5_studies import fig_resolution, fig_size, fig_ucs_y
from .ch6_8_experiments import fig_experiments, fig_force_calibration
from .ch7_cracks_grades import fig_cracks, fig_grade
from .sweeps import fig_sweeps


def make_figures(study: Study, out_dir, fmt: str = "png", experiments=None,
                 calibration=None) -> tuple:
    """Draw every figure the campaign supports into out_dir; returns (figures, skipped)
    where skipped lists the figures that could not be drawn and why. `calibration`: the
    silcsim.calibration.Calibration for the macroscopic axes (default: Table 3.3)."""
    fmt = fmt.lower()
    if fmt not in ("png", "pdf", "svg"):
        from ...errors import SilcsimError
        raise SilcsimError(f"--format {fmt}: use png, pdf or svg")
    exp = read_experiments(experiments) if not isinstance(experiments, pd.DataFrame) \
        else experiments
    w = _Writer(Path(out_dir), fmt, calibration)
    for s in select_studies(study, exp):
        fn = {"single": fig_single, "resolution": fig_resolution, "size": fig_size,
              "ucs_y": fig_ucs_y, "cracks": fig_cracks, "grade": fig_grade,
              "calibration": fig_calibration, "sweep": fig_sweeps,
              "pictures": fig_pictures, "jk": fig_jk, "tavares": fig_tavares,
              "sieve": fig_sieve, "liberation": fig_liberation,
              "impacts": fig_impacts, "vogel_peukert": fig_vogel_peukert}.get(s)
        try:
            if s == "experiments":
                fig_experiments(study, w, exp)
            elif s == "force_calibration":
                fig_force_calibration(study, w, exp)
            elif s == "energy":
                _energy_cdf(study, w, "", "energy_cdf_by_group",
                            "Cumulative specific fracture energy per sweep point", keys=[
                                k for k, c in study.swept.items() if c in study.group_columns])
            elif fn is not None:
                fn(study, w)
        except Exception as e:  # noqa: BLE001 - one bad figure must not sink the report
            w.skipped.append(f"{s}: {type(e).__name__}: {e}")
    return w.figures, w.skipped


__all__ = ["make_figures", "select_studies", "read_experiments", "FigureInfo",
           "DEFAULT_EXPERIMENTS", "match_experiments"]
