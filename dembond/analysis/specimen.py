"""specimen.png: pictures of the specimen itself from results.h5 (`dembond summarize RUN --plots`).

A section view, readable without ParaView: the x-z plane through the specimen's middle (y-z for a
specimen longest along y), each sphere the plane cuts drawn as the circle of the cut, so that
cracks inside show. With bonds, four panels: the first and the last
frame coloured by damage (the fraction of each particle's bonds gone), the breaks within two mean
radii of the plane overlaid; the last frame coloured by fragment; every break of the run projected
onto the plane, coloured by when it happened. Without bonds: the first and the last frame coloured
by displacement. Walls the plane cuts are drawn as lines (planes) or circles.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dembond.analysis.frames import RunFrames
from dembond.io.results import BOND_STATE_CODES

AXES = "xyz"
CRACK_SLAB_RADII = 2.0
FRAGMENT_COLOURS = 20  # the tab20 palette; the largest fragment is grey, single particles dark


def _mm(x: float) -> str:
    return f"{round(x * 1e3, 2) + 0.0:g}"  # + 0.0: no "-0"


def section_axes(position: np.ndarray, radius: np.ndarray) -> tuple[int, int, int, float]:
    """(normal axis, horizontal axis, vertical axis, plane offset) of the section view: the x-z
    plane through the middle (the decks load along z: platens, noses, indenters, gravity), or the
    y-z plane for a specimen longest along y."""
    lo, hi = (position - radius[:, None]).min(axis=0), (position + radius[:, None]).max(axis=0)
    extent = hi - lo
    normal = 0 if extent[1] > max(extent[0], extent[2]) else 1
    horizontal = 1 - normal
    return normal, horizontal, 2, float(0.5 * (lo[normal] + hi[normal]))


def _cut(position, radius, normal, offset):
    """Indices of the spheres the plane cuts and their circles' radii."""
    d = position[:, normal] - offset
    cut = np.flatnonzero(np.abs(d) < radius)
    return cut, np.sqrt(radius[cut] ** 2 - d[cut] ** 2)


def _draw_particles(ax, position, radius, view, values, cmap, norm):
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle

    normal, h, v, offset = view
    cut, r = _cut(position, radius, normal, offset)
    circles = PatchCollection([Circle((position[i, h] * 1e3, position[i, v] * 1e3), rr * 1e3)
                               for i, rr in zip(cut, r)], cmap=cmap, norm=norm, linewidths=0.2, edgecolors="0.3")
    if values.ndim == 1:  # mapped through cmap and norm
        circles.set_array(values[cut])
    else:  # RGBA rows
        circles.set_facecolors(values[cut])
    ax.add_collection(circles)
    return circles


def _draw_walls(ax, walls, view, limits):
    normal, h, v, offset = view
    for wall in walls:
        p = wall["position"]
        if p is None:
            continue
        axis = np.asarray(wall["axis"], dtype=np.float64)
        if wall["shape"] == "plane" and abs(axis[normal]) < 1e-9:  # a line across the view
            n2 = np.array([axis[h], axis[v]])
            along = np.array([-n2[1], n2[0]])
            span = max(limits[1] - limits[0], limits[3] - limits[2])
            centre = np.array([p[h], p[v]]) * 1e3
            ends = np.array([centre - span * along, centre + span * along])
            ax.plot(ends[:, 0], ends[:, 1], color="0.25", lw=2.0)
        elif wall["shape"] in ("sphere", "cylinder"):
            d = p[normal] - offset
            if wall["shape"] == "cylinder" and abs(abs(axis[normal]) / np.linalg.norm(axis) - 1.0) > 1e-6:
                continue  # a cylinder lying in the view plane: its cut is not a circle
            if wall["shape"] == "sphere" and abs(d) >= wall["radius"]:
                continue
            r = np.sqrt(wall["radius"] ** 2 - d ** 2) if wall["shape"] == "sphere" else wall["radius"]
            from matplotlib.patches import Circle

            ax.add_patch(Circle((p[h] * 1e3, p[v] * 1e3), r * 1e3, fill=False, color="0.25", lw=2.0))


def _draw_cracks(ax, cracks, view, radius, slab=True):
    normal, h, v, offset = view
    keep = np.abs(cracks["position"][:, normal] - offset) < CRACK_SLAB_RADII * radius.mean() if slab else \
        np.ones(cracks["mode"].shape[0], bool)
    for mode, marker, label in ((1, "x", "tensile break"), (2, "+", "shear break")):
        sel = keep & (cracks["mode"] == mode)
        if np.any(sel):
            ax.plot(cracks["position"][sel, h] * 1e3, cracks["position"][sel, v] * 1e3, marker, ms=3.5, mew=0.9,
                    color="k", ls="none", label=label)


def _frame_axes(ax, limits, view, title):
    _, h, v, _ = view
    ax.set_xlim(limits[0], limits[1])
    ax.set_ylim(limits[2], limits[3])
    ax.set_aspect("equal")
    ax.set_xlabel(f"{AXES[h]} [mm]")
    ax.set_ylabel(f"{AXES[v]} [mm]")
    ax.set_title(title, fontsize="medium")


def _fragment_colours(fragment, sizes):
    from matplotlib import colormaps

    palette = colormaps["tab20"]
    colours = palette((fragment - 1) % FRAGMENT_COLOURS)
    colours[fragment == 0] = (0.75, 0.75, 0.75, 1.0)
    colours[sizes[fragment] == 1] = (0.25, 0.25, 0.25, 1.0)
    return colours


def write_specimen_picture(run_dir, figure_class, canvas_class, save) -> Path | None:
    """specimen.png of the run (see the module docstring); None when results.h5 has no frames."""
    from matplotlib.colors import Normalize

    run_dir = Path(run_dir)
    if not (run_dir / "results.h5").is_file():
        return None
    with RunFrames(run_dir) as run:
        if len(run) == 0:
            return None
        first, last = run.particles(0), run.particles(len(run) - 1)
        view = section_axes(first["position"], run.radius)
        _, h, v, _ = view
        both = np.concatenate([first["position"], last["position"]])
        pad = run.radius.max()
        limits = [1e3 * (both[:, h].min() - 2 * pad), 1e3 * (both[:, h].max() + 2 * pad),
                  1e3 * (both[:, v].min() - 2 * pad), 1e3 * (both[:, v].max() + 2 * pad)]
        width, height = limits[1] - limits[0], limits[3] - limits[2]
        aspect = width / height
        panel_width = float(np.clip(4.2 * aspect, 3.0, 7.0))
        panel = (panel_width, float(np.clip(panel_width / aspect, 1.6, 5.5)) + 0.9)  # + titles and labels
        stamp = [f"t = {run.times[k] * 1e3:.4g} ms" for k in (0, len(run) - 1)]
        walls = [run.wall_state(0), run.wall_state(len(run) - 1)]
        name = run_dir.name
        if not run.has_bonds:
            fig = figure_class(figsize=(2 * panel[0] + 1.2, panel[1] + 0.4), layout="constrained")
            speed_norm = Normalize(0.0, max(float(np.linalg.norm(last["displacement"], axis=1).max()), 1e-30) * 1e3)
            for k, (frame, label) in enumerate(((first, stamp[0]), (last, stamp[1]))):
                ax = fig.add_subplot(1, 2, k + 1)
                shown = _draw_particles(ax, frame["position"], run.radius, view,
                                        np.linalg.norm(frame["displacement"], axis=1) * 1e3, "viridis", speed_norm)
                _draw_walls(ax, walls[k], view, limits)
                _frame_axes(ax, limits, view, f"{label}")
            fig.suptitle(f"{name}: section {AXES[view[0]]} = {_mm(view[3])} mm", fontsize="medium")
            fig.colorbar(shown, ax=fig.axes, label="displacement [mm]", shrink=0.8)
            return save(fig, canvas_class, run_dir / "specimen.png")
        cracks_last = run.cracks(len(run) - 1)
        fig = figure_class(figsize=(2 * panel[0] + 1.6, 2 * panel[1] + 0.4), layout="constrained")
        damage_norm = Normalize(0.0, 1.0)
        for k, (frame, label) in enumerate(((first, stamp[0]), (last, stamp[1]))):
            ax = fig.add_subplot(2, 2, k + 1)
            shown = _draw_particles(ax, frame["position"], run.radius, view, frame["damage"], "YlOrRd", damage_norm)
            _draw_walls(ax, walls[k], view, limits)
            _draw_cracks(ax, run.cracks(0 if k == 0 else len(run) - 1), view, run.radius)
            _frame_axes(ax, limits, view, f"damage, {label}")
        fig.colorbar(shown, ax=fig.axes[:2], label="damage (fraction of bonds broken)", shrink=0.8)
        handles = fig.axes[1].get_legend_handles_labels()[0]
        if handles:
            fig.axes[1].legend(loc="upper right", fontsize="x-small", framealpha=0.8)

        ax = fig.add_subplot(2, 2, 3)
        sizes = np.bincount(last["fragment"])
        _draw_particles(ax, last["position"], run.radius, view, _fragment_colours(last["fragment"], sizes), None,
                        None)
        _draw_walls(ax, walls[1], view, limits)
        pieces = int(np.count_nonzero(sizes > 1))
        _frame_axes(ax, limits, view, f"fragments, {stamp[1]}: {pieces} of 2+ particles\n"
                                      f"(largest {sizes[0]}: grey; {int(np.count_nonzero(sizes == 1))} single: dark)")

        ax = fig.add_subplot(2, 2, 4)
        ax.scatter(last["position"][:, h] * 1e3, last["position"][:, v] * 1e3, s=2, color="0.85", lw=0)
        broke = cracks_last["mode"] != BOND_STATE_CODES["lost"]
        if np.any(broke):
            shown = ax.scatter(cracks_last["position"][broke, h] * 1e3, cracks_last["position"][broke, v] * 1e3, s=6,
                               c=cracks_last["time"][broke] * 1e3, cmap="plasma", lw=0)
            fig.colorbar(shown, ax=ax, label="break time [ms]", shrink=0.8)
        count = int(np.count_nonzero(broke))
        _frame_axes(ax, limits, view, f"all {count} break{'' if count == 1 else 's'} to {stamp[1]}\n"
                                      f"(seen through the specimen along {AXES[view[0]]})")
        fig.suptitle(f"{name}: section {AXES[view[0]]} = {_mm(view[3])} mm", fontsize="medium")
        return save(fig, canvas_class, run_dir / "specimen.png")
