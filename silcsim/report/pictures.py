"""3D pictures of runs (matplotlib, no ParaView): the thesis's Figs 4.5-4.10 (stress at
times of the impact), 7.11 / A.2-A.6 (where bonds broke) and the fragments.

Sources, both written by the SILC test:

- ``final_state.npz`` of every run: final positions, radii, bonds, which broke and when,
  fragment labels -> fragments coloured by label (major fragments in distinct colours,
  the rest grey) and broken-bond locations coloured by the time they broke;
- ``snapshots/*.npz`` at ``output.snapshot_times``: positions and the von Mises stress
  of Eq. 4.6 (voxel average) per sphere -> stress pictures.

The view looks at the specimen from the front-top (elevation 20 degrees), the ball coming
from +y; specimens lying along z are seen across their axis, so a cleaved cylinder shows
its two halves side by side.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["read_final_state", "has_final_state", "read_snapshots",
           "draw_fragments", "draw_broken_bonds",
           "draw_stress", "draw_stress_section", "section_axis", "MAJOR_COLOURS"]

#: colours of the major fragments, largest first (tab10 without its grey)
MAJOR_COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b",
                 "#e377c2", "#bcbd22", "#17becf")
MINOR = "#c8c8c8"


def read_final_state(out_dir) -> dict | None:
    """The final state of a run, or None when the run predates the bonds/radii fields."""
    p = Path(out_dir) / "final_state.npz"
    if not p.is_file():
        return None
    with np.load(p) as z:
        d = {k: z[k] for k in z.files}
    return d if {"x", "r", "bonds", "alive", "labels"} <= set(d) else None


def has_final_state(out_dir) -> bool:
    """Does the run have a final state with the fields the pictures need? (reads only the
    archive's index, not its arrays)"""
    p = Path(out_dir) / "final_state.npz"
    if not p.is_file():
        return False
    with np.load(p) as z:
        return {"x", "r", "bonds", "alive", "labels"} <= set(z.files)


def read_snapshots(out_dir) -> list[dict]:
    """The run's stress snapshots, in time order."""
    folder = Path(out_dir) / "snapshots"
    out = []
    for p in sorted(folder.glob("t*.npz")) if folder.is_dir() else []:
        with np.load(p) as z:
            out.append({k: z[k] for k in z.files})
    return sorted(out, key=lambda d: float(d["time_after_contact_ms"]))


def _sizes(ax, r, x):
    """Marker areas (points^2) so that spheres look about their size in the view."""
    fig = ax.figure
    span = float(np.ptp(x, axis=0).max()) or 1.0
    width_pt = fig.get_size_inches()[0] * 72.0 / max(len(fig.axes), 1)
    d_pt = 2.0 * r / span * width_pt * 0.55
    return np.clip(d_pt, 0.5, None) ** 2


def _frame(ax, x):
    lo, hi = x.min(axis=0), x.max(axis=0)
    c, h = 0.5 * (lo + hi), 0.5 * float(np.max(hi - lo)) or 1.0
    # the engine's y is up: plot (x, z, y) so that matplotlib's vertical axis is y
    ax.set_xlim(c[0] - h, c[0] + h)
    ax.set_ylim(c[2] - h, c[2] + h)
    ax.set_zlim(c[1] - h, c[1] + h)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=20, azim=-60)
    ax.set_xlabel("x (mm)", fontsize=7, labelpad=-8)
    ax.set_ylabel("z (mm)", fontsize=7, labelpad=-8)
    ax.set_zlabel("y (mm)", fontsize=7, labelpad=-8)
    ax.tick_params(labelsize=6, pad=-3)


def _scatter(ax, x, r, colours, **kw):
    order = np.argsort(x[:, 2])          # back to front along the view depth
    return ax.scatter(x[order, 0], x[order, 2], x[order, 1], s=_sizes(ax, r, x)[order],
                      c=colours[order] if np.ndim(colours) else colours, depthshade=False,
                      edgecolors="none", **kw)


def fragment_colours(labels: np.ndarray, r: np.ndarray, major_fraction: float):
    """One colour per sphere: the major fragments (mass >= major_fraction of the total)
    in MAJOR_COLOURS, largest first; every other fragment grey. Returns (colours, number
    of major fragments)."""
    mass = np.bincount(labels, weights=r ** 3)
    order = np.argsort(-mass)
    major = [k for k in order if mass[k] >= major_fraction * mass.sum()]
    col = np.array([MINOR] * len(mass), dtype=object)
    for i, k in enumerate(major):
        col[k] = MAJOR_COLOURS[i % len(MAJOR_COLOURS)]
    return col[labels], len(major)


def draw_fragments(ax, state: dict, major_fraction: float = 0.1) -> int:
    """Final positions coloured by fragment; returns the number of major fragments."""
    colours, n_major = fragment_colours(state["labels"], state["r"], major_fraction)
    _scatter(ax, state["x"], state["r"], colours)
    _frame(ax, state["x"])
    return n_major


def broken_bond_points(state: dict, positions: str = "x0"):
    """Midpoints of the broken bonds (on the initial positions by default, where the
    crack pattern reads best) and the time each broke after first contact (ms)."""
    x = state.get(positions, state["x"])
    b = state["bonds"][~state["alive"].astype(bool)]
    mid = 0.5 * (x[b[:, 0]] + x[b[:, 1]])
    t = np.full(len(b), np.nan)
    if "break_step" in state and "dt_ms" in state and "contact_step" in state:
        bs = state["break_step"][~state["alive"].astype(bool)].astype(float)
        t = (bs - float(state["contact_step"])) * float(state["dt_ms"])
    return mid, t


def draw_broken_bonds(ax, state: dict):
    """The intact specimen as faint spheres, the broken bonds as points coloured by the
    time they broke. Returns the colour mappable (None without break times)."""
    x0 = state.get("x0", state["x"])
    # the specimen as small faint dots: big markers would hide the points behind them
    ax.scatter(x0[:, 0], x0[:, 2], x0[:, 1], s=1.0, c="#b0b0b0", alpha=0.25,
               depthshade=False, edgecolors="none")
    mid, t = broken_bond_points(state)
    sc = None
    if len(mid):
        if np.isfinite(t).any():
            order = np.argsort(mid[:, 2])
            sc = ax.scatter(mid[order, 0], mid[order, 2], mid[order, 1], s=9, c=t[order],
                            cmap="plasma", depthshade=False, edgecolors="none")
        else:
            ax.scatter(mid[:, 0], mid[:, 2], mid[:, 1], s=9, c="#c0392b", depthshade=False)
    _frame(ax, x0)
    return sc


def draw_stress(ax, snap: dict, vmax: float | None = None):
    """Spheres coloured by the von Mises stress of their voxel (Eq. 4.6), MPa."""
    vm = snap["particle_von_mises_MPa"]
    vmax = float(np.nanpercentile(vm, 99)) if vmax is None else vmax
    order = np.argsort(snap["x"][:, 2])
    x, r = snap["x"], snap["r"]
    sc = ax.scatter(x[order, 0], x[order, 2], x[order, 1], s=_sizes(ax, r, x)[order],
                    c=vm[order], cmap="jet", vmin=0.0, vmax=max(vmax, 1e-9),
                    depthshade=False, edgecolors="none")
    _frame(ax, x)
    return sc


def section_axis(cylinder_axis: str | None) -> int:
    """The coordinate normal to the picture plane: across a cylinder lying along x or z
    (its circular section, ball above, rod below), else z (the x-y plane)."""
    return 0 if cylinder_axis == "x" else 2


def draw_stress_section(ax, snap: dict, vmax: float, normal: int = 2,
                        ball_y: float | None = None, ball_radius: float | None = None,
                        cmap: str = "viridis"):
    """A section through the impact point: every sphere the mid-plane (coordinate
    `normal` = 0) cuts, drawn as its cut disc coloured by the von Mises stress of its
    voxel (Eq. 4.6, MPa); the ball's section above (at ball_y) and the rod plane y = 0
    below. Returns the colour mappable."""
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle, Rectangle

    x, r = snap["x"], snap["r"]
    vm = snap["particle_von_mises_MPa"]
    u = 2 if normal == 0 else 0              # the horizontal axis of the picture
    d = x[:, normal]
    cut = np.abs(d) < r
    rc = np.sqrt(np.maximum(r[cut] ** 2 - d[cut] ** 2, 0.0))
    discs = [Circle((a, b), rr) for a, b, rr in zip(x[cut, u], x[cut, 1], rc)]
    pc = PatchCollection(discs, cmap=cmap, edgecolor="none")
    pc.set_array(vm[cut])
    pc.set_clim(0.0, max(vmax, 1e-9))
    ax.add_collection(pc)
    lo = np.array([x[:, u].min() - r.max(), min(x[:, 1].min() - r.max(), 0.0)])
    hi = np.array([x[:, u].max() + r.max(), x[:, 1].max() + r.max()])
    span = float(max(hi - lo))
    # the rod (the plane y = 0 the specimen lies on) and the ball's section
    ax.add_patch(Rectangle((lo[0] - 0.1 * span, -0.06 * span), (hi[0] - lo[0]) + 0.2 * span,
                           0.06 * span, facecolor="0.55", edgecolor="none", zorder=3))
    if ball_y is not None and ball_radius:
        ax.add_patch(Circle((0.0, ball_y), ball_radius, facecolor="0.82", edgecolor="0.35",
                            lw=0.8, zorder=3))
    ax.set_xlim(lo[0] - 0.08 * span, hi[0] + 0.08 * span)
    ax.set_ylim(-0.08 * span, hi[1] + 0.2 * span)
    ax.set_aspect("equal")
    names = "xyz"
    ax.set_xlabel(f"{names[u]} (mm)", fontsize=7)
    ax.set_ylabel("y (mm)", fontsize=7)
    ax.tick_params(labelsize=6)
    return pc
