"""silcsim.experiments: the virtual tests (SILC; UCS and tension come with calibration)."""
from __future__ import annotations

from pathlib import Path

from ..errors import SilcsimError


def run_job(cfg: dict, out_dir, *, progress: bool | None = None, resume: bool = False,
            checkpoint_every: int | None = None) -> dict:
    """Run the experiment a resolved config names into out_dir; returns its summary row.
    The job is done when out_dir/summary.parquet exists (written last, atomically)."""
    kind = cfg.get("experiment", "silc")
    if kind == "silc":
        from .silc import run_silc
        return run_silc(cfg, Path(out_dir), progress=progress, resume=resume,
                        checkpoint_every=checkpoint_every)
    raise SilcsimError(f"experiment: '{kind}' is not available yet (use silc)")


__all__ = ["run_job"]
