"""Lossless specimen files: numpy .npz with every array plus meta as JSON."""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ..errors import SilcsimError
from ..layout import BinaryReadError, check_binary
from .model import Specimen

_ARRAYS = ("positions", "radii", "tags", "ids", "bonds", "bond_tags", "bond_material",
           "phase", "grain")
FORMAT = "silcsim-specimen-1"


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"meta value of type {type(o).__name__} is not JSON-serialisable")


def save_npz(spec: Specimen, path: str | os.PathLike) -> None:
    """Write spec to a compressed .npz (temporary name, then rename)."""
    path = Path(path)
    arrays = {k: getattr(spec, k) for k in _ARRAYS}
    meta = json.dumps(spec.meta, default=_json_default)
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez_compressed(tmp, format=np.array(FORMAT), meta=np.array(meta), **arrays)
    os.replace(tmp, path)


def load_npz(path: str | os.PathLike) -> Specimen:
    """Read a specimen written by `save_npz`."""
    path = Path(path)
    try:
        check_binary(path, "npz")
        with np.load(path, allow_pickle=False) as z:
            if "format" not in z or str(z["format"]) != FORMAT:
                raise SilcsimError(f"{path}: not a silcsim specimen file (.npz from save_npz)")
            arrays = {k: z[k] for k in _ARRAYS}
            meta = json.loads(str(z["meta"]))
    except OSError as e:
        raise SilcsimError(f"cannot read specimen file {path}: {e}") from None
    except BinaryReadError as e:
        raise SilcsimError(f"specimen file {e}") from None
    except (ValueError, KeyError) as e:
        raise SilcsimError(f"{path}: damaged specimen file ({e})") from None
    return Specimen(meta=meta, **arrays)
