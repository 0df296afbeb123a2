"""silcsim.experiments: the virtual tests: SILC impact, uniaxial compression, direct tension,
drop weight, target impact."""
from __future__ import annotations

from pathlib import Path

from ..errors import SilcsimError


def run_job(cfg: dict, out_dir, *, progress: bool | None = None, resume: bool = False,
            checkpoint_every: int | None = None) -> dict:
    """Run the experiment a resolved config names into out_dir; returns its summary row.
    The job is done when out_dir/summary.parquet exists (written last, atomically)."""
    kind = cfg.get("experiment", "silc")
    if kind == "silc" and cfg["ball"]["impacts"] > 1:
        from .repeated import run_repeated
        return run_repeated(cfg, Path(out_dir), progress=progress, resume=resume,
                            checkpoint_every=checkpoint_every)
    if kind == "silc":
        from .silc import run_silc
        return run_silc(cfg, Path(out_dir), progress=progress, resume=resume,
                        checkpoint_every=checkpoint_every)
    if kind in ("ucs", "tension"):
        from .ucs import run_ucs
        return run_ucs(cfg, Path(out_dir), progress=progress, resume=resume,
                       checkpoint_every=checkpoint_every)
    if kind in ("drop_weight", "target_impact"):
        from . import impact
        run = impact.run_drop_weight if kind == "drop_weight" else impact.run_target_impact
        return run(cfg, Path(out_dir), progress=progress, resume=resume,
                   checkpoint_every=checkpoint_every)
    raise SilcsimError(f"experiment: unknown experiment '{kind}' (use silc, ucs, tension, "
                       f"drop_weight or target_impact)")


__all__ = ["run_job"]
