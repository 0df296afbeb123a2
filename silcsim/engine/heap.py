"""The process heap for the engine's large short-lived arrays.

A neighbour-list update allocates the new list (tens of MB at 40k spheres) and frees the
old one every few steps. By default glibc hands such blocks straight back to the kernel
(mmap/munmap, or a trim of the heap top), so every update writes into fresh pages that
the kernel must fault in and zero, one per 4 kB: measured at 41k spheres, 7 of the 12 ms
of a list refresh. Keeping freed memory in the heap for reuse removes that cost; the
resident size then stays near its peak instead of falling between updates.
"""
import ctypes
import sys

_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3   # glibc's mallopt parameters
KEEP_BYTES = 1 << 30    # blocks below this come from the heap; free space up to it is kept


def keep_freed_memory() -> bool:
    """Ask glibc to serve blocks below KEEP_BYTES from the heap and to keep up to that much
    freed memory (mallopt); returns whether it did (False off glibc, e.g. macOS, musl)."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    return bool(mallopt(_M_MMAP_THRESHOLD, KEEP_BYTES)) and bool(
        mallopt(_M_TRIM_THRESHOLD, KEEP_BYTES))
