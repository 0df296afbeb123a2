"""The results-folder layout and its durable writes, in one place.

A run's folder (``silcsim simulate --out DIR``, or ``<results>/jobs/<job id>/`` in a
campaign) holds the files named here; every write goes to a temporary name in the same
folder, is flushed to disk (fsync of the file, then of the folder after the rename) and
renamed over the target, so a kill or a power cut at any moment leaves either the old file
or the new one, never half of one. ``summary.parquet`` is written last: it marks the run
done, and ``read_summary`` accepts it only if it reads back whole and carries the run's
job id.
"""
from __future__ import annotations

import io
import json
import math
import os
from pathlib import Path

__all__ = ["SUMMARY", "SUMMARY_JSON", "TIMESERIES", "FRAGMENTS", "SIEVE", "CONFIG",
           "FINAL_STATE", "CHECKPOINT", "CHECKPOINT_META", "SNAPSHOTS", "VTK", "ERROR",
           "RUNNING", "LOG", "atomic_write_bytes", "atomic_write_text", "write_parquet",
           "write_json", "write_npz", "read_summary", "summary_intact", "strict_json",
           "versions", "strict_dumps"]

SUMMARY = "summary.parquet"          # one row; written last: the run is done
SUMMARY_JSON = "summary.json"
TIMESERIES = "timeseries.parquet"
FRAGMENTS = "fragments.parquet"
SIEVE = "sieve.parquet"
STRESS_STRAIN = "stress_strain.parquet"   # UCS / tension tests
LIBERATION = "liberation.parquet"      # two-phase specimens: the liberation spectrum
IMPACTS = "impacts.parquet"          # repeated impacts: one row per impact
CONFIG = "config.yaml"
FINAL_STATE = "final_state.npz"
CHECKPOINT = "checkpoint.npz"
CHECKPOINT_META = "checkpoint.json"
SNAPSHOTS = "snapshots"
VTK = "vtk"
ERROR = "error.json"                 # a campaign job failed: one-line error, attempts
RUNNING = "running.json"             # a process is running the job (host, pid, SLURM ids)
LOG = "log.txt"


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _durable_write(path, write) -> None:
    """Call write(file) on a temporary file beside `path`, fsync it, rename it over `path`,
    fsync the folder; a failure leaves `path` as it was and no temporary file."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with open(tmp, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise
    _fsync_dir(path.parent)


def atomic_write_bytes(path, data: bytes) -> None:
    """Write `data` to `path` durably: temporary file, fsync, rename, fsync the folder."""
    _durable_write(path, lambda f: f.write(data))


def atomic_write_text(path, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def write_parquet(df, path) -> None:
    buf = io.BytesIO()
    df.to_parquet(buf, index=False)
    atomic_write_bytes(path, buf.getvalue())


def write_parquet_chunks(frames, path) -> None:
    """Write DataFrames of the same columns as the row groups of one Parquet file,
    durably, holding one of them in memory at a time (a job manifest of any size)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    def write(f):
        writer = None
        for df in frames:
            t = pa.Table.from_pandas(df, preserve_index=False)
            if writer is None:
                writer = pq.ParquetWriter(f, t.schema)
            writer.write_table(t.cast(writer.schema))
        if writer is not None:
            writer.close()

    _durable_write(path, write)


class TextReadError(ValueError):
    """A file that is not bounded text (read_text_bounded): `reason` is "size", "nul" or
    "utf8", with the size, the offset and line of the bad byte, and the byte."""

    def __init__(self, reason: str, size: int = 0, offset: int = 0, line: int = 0,
                 byte: int = 0):
        super().__init__(reason)
        self.reason, self.size, self.offset, self.line, self.byte = (reason, size, offset,
                                                                     line, byte)


def read_text_bounded(path, limit: int) -> str:
    """A file as UTF-8 text (a BOM dropped), at most `limit` bytes, with no NUL byte;
    anything else raises TextReadError (OSError passes through): the callers word the
    one-line error for their file."""
    path = Path(path)
    size = path.stat().st_size
    if size > limit:
        raise TextReadError("size", size=size)
    data = path.read_bytes()
    nul = data.find(b"\x00")
    if nul >= 0:
        raise TextReadError("nul", offset=nul, line=data[:nul].count(b"\n") + 1)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise TextReadError("utf8", offset=e.start, line=data[:e.start].count(b"\n") + 1,
                            byte=data[e.start]) from None


# bounds on the binary files silcsim reads (a crafted or damaged file is an input error,
# not a memory blow-up): a surface mesh, a specimen or checkpoint .npz (uncompressed
# members), a Parquet table
MAX_MESH_BYTES = 512 * 2**20
MAX_NPZ_BYTES = 8 * 2**30
MAX_PARQUET_BYTES = 4 * 2**30
MAX_PARQUET_ROWS = 50_000_000


class BinaryReadError(ValueError):
    """A binary file over its bound (check_binary); the message is one line."""


def check_binary(path, kind: str) -> None:
    """Refuse `path` before it is read where it is larger than silcsim reads for `kind`
    ("mesh", "npz", "parquet"): the file's size, an .npz's uncompressed members (a zip
    bomb), a Parquet file's row count. Raises BinaryReadError (OSError passes through)."""
    import zipfile

    path = Path(path)
    size = path.stat().st_size
    limit = {"mesh": MAX_MESH_BYTES, "npz": MAX_NPZ_BYTES, "parquet": MAX_PARQUET_BYTES}[kind]
    mb = 2**20
    if size > limit:
        raise BinaryReadError(f"{path}: {size / mb:,.0f} MB, more than silcsim reads as a "
                              f"{kind} file ({limit / mb:,.0f} MB)")
    if kind == "npz":
        try:
            with zipfile.ZipFile(path) as z:
                unpacked = sum(i.file_size for i in z.infolist())
        except (zipfile.BadZipFile, EOFError, ValueError) as e:
            raise BinaryReadError(f"{path}: not an .npz archive ({e})") from None
        if unpacked > limit:
            raise BinaryReadError(f"{path}: unpacks to {unpacked / mb:,.0f} MB, more than "
                                  f"silcsim reads from an .npz ({limit / mb:,.0f} MB)")
    elif kind == "parquet":
        import pyarrow.parquet as pq

        try:
            rows = pq.ParquetFile(path).metadata.num_rows
        except Exception as e:  # noqa: BLE001 - pyarrow raises several types
            raise BinaryReadError(f"{path}: not a Parquet file ({e.__class__.__name__})") \
                from None
        if rows > MAX_PARQUET_ROWS:
            raise BinaryReadError(f"{path}: {rows:,} rows, more than silcsim reads from a "
                                  f"table ({MAX_PARQUET_ROWS:,})")


def strict_json(obj):
    """`obj` with NaN and infinities as None (JSON null): strict JSON readers reject the
    bare NaN that Python's json module writes."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: strict_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [strict_json(v) for v in obj]
    if hasattr(obj, "item") and not isinstance(obj, (str, bytes)):   # numpy scalars
        try:
            return strict_json(obj.item())
        except (TypeError, ValueError):
            return obj
    return obj


def strict_dumps(obj, **kw) -> str:
    """json.dumps as strict JSON: NaN and infinities are null (what scripts can read)."""
    kw.pop("default", None)
    return json.dumps(strict_json(obj), allow_nan=False, default=str, **kw)


def write_json(obj, path) -> None:
    atomic_write_text(path, json.dumps(strict_json(obj), indent=1, default=str,
                                       allow_nan=False))


def write_npz(path, compressed: bool = True, **arrays) -> None:
    """numpy arrays as .npz, durably (streamed to a temporary file, fsync, rename)."""
    import numpy as np

    save = np.savez_compressed if compressed else np.savez
    _durable_write(path, lambda f: save(f, **arrays))


def versions() -> dict:
    """What made a result: silcsim (and its git commit when run from a checkout), numpy,
    numba, Python; every summary carries these, and aggregate flags a folder mixing them."""
    import platform
    import sys

    from . import __version__

    out = {"silcsim_version": __version__, "python_version": platform.python_version()}
    for mod in ("numpy", "numba"):
        m = sys.modules.get(mod)
        out[f"{mod}_version"] = getattr(m, "__version__", None) if m else None
    out["silcsim_commit"] = _git_commit()
    return out


_COMMIT: list = []


def _git_commit():
    if not _COMMIT:
        import subprocess

        here = Path(__file__).resolve().parent.parent
        commit = None
        if (here / ".git").exists():
            try:
                r = subprocess.run(["git", "-C", str(here), "rev-parse", "--short=12", "HEAD"],
                                   capture_output=True, text=True, timeout=5)
                commit = r.stdout.strip() or None if r.returncode == 0 else None
            except (OSError, subprocess.SubprocessError):
                commit = None
        _COMMIT.append(commit)
    return _COMMIT[0]


def summary_intact(folder) -> bool:
    """A cheap check that the summary is a whole Parquet file (magic at both ends): what
    job_state uses for many jobs; read_summary does the full check."""
    p = Path(folder) / SUMMARY
    try:
        size = p.stat().st_size
        if size < 12:
            return False
        with open(p, "rb") as f:
            head = f.read(4)
            f.seek(size - 4)
            tail = f.read(4)
        return head == b"PAR1" and tail == b"PAR1"
    except OSError:
        return False


def read_summary(folder, job_id: str | None = None):
    """The run's summary row as a dict, or None when the folder has no usable summary:
    missing, unreadable (truncated by a crash or a full disk) or, with `job_id`, made by
    another configuration."""
    p = Path(folder) / SUMMARY
    if not p.is_file():
        return None
    try:
        import pyarrow.parquet as pq

        if pq.ParquetFile(p).metadata.num_rows != 1:   # (bounded: never read a big one)
            return None
        rows = pq.read_table(p).to_pylist()
    except Exception:  # noqa: BLE001 - any unreadable file is "not done"
        return None
    if len(rows) != 1:
        return None
    if job_id is not None and rows[0].get("job_id") != job_id:
        return None
    return rows[0]
