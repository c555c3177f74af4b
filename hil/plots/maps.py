"""Heat maps of a stick-slip map: stick fraction, SSI and bit-speed error over its first two
axes (the worst value over any further axis), in the user's units, each with the stick-slip
boundary drawn: the cell edges between a cell with stick-slip (``stick_slip`` of its
summary, on any further axis) and a neighbour without."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from hil.units import SI, Units

PANELS = (
    ("stick_fraction", "stick fraction (share of the window stuck)", "magma_r", (0.0, 1.0)),
    ("ssi", "stick-slip severity (max - min) / (2 mean)", "viridis", (0.0, None)),
    ("bit_speed_error", "|bit-speed error| (fraction of the request)", "cividis", (0.0, None)),
)
AXIS_QUANTITY = {"omega0": "speed", "wob": "force", "weight_on_bit_n": "force"}


def _axis_values(name: str, values: list[float], units: Units) -> tuple[np.ndarray, str]:
    quantity = AXIS_QUANTITY.get(name)
    if quantity is None:
        return np.asarray(values), name
    shown = np.array([units.show(quantity, v) for v in values])
    return shown, f"{name} [{units.label(quantity)}]"


def _grid(document: dict[str, Any], metric: str) -> np.ndarray:
    """The metric over the first two axes; the worst (largest) over the others.  A stalled
    bit has no SSI: it counts as the worst, 1."""
    axes = list(document["axes"])
    shape = tuple(len(document["axes"][a]) for a in axes[:2])
    grid = np.full(shape if len(shape) == 2 else (shape[0], 1), np.nan)
    index = [{v: i for i, v in enumerate(document["axes"][a])} for a in axes[:2]]
    for cell in document["cells"]:
        value = cell.get(metric)
        value = 1.0 if value is None else abs(float(value))
        i = index[0][cell[axes[0]]]
        j = index[1][cell[axes[1]]] if len(axes) > 1 else 0
        grid[i, j] = value if np.isnan(grid[i, j]) else max(grid[i, j], value)
    return grid


def cell_edges(centres: np.ndarray) -> np.ndarray:
    """The edges of cells drawn around ``centres`` (as ``pcolormesh(shading="nearest")``
    draws them): midway between neighbours, half a step beyond the ends (one cell: 1 wide)."""
    c = np.asarray(centres, dtype=float)
    if len(c) == 1:
        return np.array([c[0] - 0.5, c[0] + 0.5])
    mids = 0.5 * (c[1:] + c[:-1])
    return np.concatenate([[c[0] - (mids[0] - c[0])], mids, [c[-1] + (c[-1] - mids[-1])]])


Segment = tuple[tuple[float, float], tuple[float, float]]


def boundary_segments(flags: np.ndarray, x: np.ndarray, y: np.ndarray) -> list[Segment]:
    """The cell edges between a cell flagged (stick-slip) and an unflagged neighbour;
    ``flags[i, j]`` is the cell at ``x[i], y[j]``."""
    xe, ye = cell_edges(x), cell_edges(y)
    segments: list[Segment] = []
    for i in range(flags.shape[0] - 1):
        for j in range(flags.shape[1]):
            if flags[i, j] != flags[i + 1, j]:
                segments.append(((xe[i + 1], ye[j]), (xe[i + 1], ye[j + 1])))
    for i in range(flags.shape[0]):
        for j in range(flags.shape[1] - 1):
            if flags[i, j] != flags[i, j + 1]:
                segments.append(((xe[i], ye[j + 1]), (xe[i + 1], ye[j + 1])))
    return segments


def plot_map(document: dict[str, Any], folder: Path, units: Units = SI) -> list[str]:
    """One PNG per metric in ``folder``; returns their paths."""
    import matplotlib.pyplot as plt

    from hil.plots.runs import save_figure

    axes = list(document["axes"])
    x, x_label = _axis_values(axes[0], document["axes"][axes[0]], units)
    if len(axes) > 1:
        y, y_label = _axis_values(axes[1], document["axes"][axes[1]], units)
    else:
        y, y_label = np.array([0.0]), ""
    rest = axes[2:]
    flags = _grid(document, "stick_slip") > 0.5
    boundary = boundary_segments(flags, x, y)
    written = []
    for metric, title, cmap, (low, high) in PANELS:
        grid = _grid(document, metric)
        fig, ax = plt.subplots(figsize=(7.5, 5.5))
        mesh = ax.pcolormesh(
            x, y, grid.T, shading="nearest", cmap=cmap, vmin=low, vmax=high, rasterized=True
        )
        bar = fig.colorbar(mesh, ax=ax)
        bar.set_label(metric)
        ax.set_xlabel(x_label)
        ax.set_ylabel(y_label)
        ax.ticklabel_format(useOffset=False, style="plain", axis="both")
        _draw_boundary(ax, boundary, flags, _estimated(document, axes, units))
        note = f"; worst over {', '.join(rest)}" if rest else ""
        ax.set_title(f"{document['controller']}: {title}{note}", fontsize=10)
        path = folder / f"map_{metric}.png"
        save_figure(fig, path)
        written.append(str(path))
    return written


def _estimated(
    document: dict[str, Any], axes: list[str], units: Units
) -> tuple[np.ndarray, np.ndarray] | None:
    """The controller's boundary in the plot's x, y (an ``omega0`` x ``wob`` map only)."""
    points = document.get("estimated_floor") or []
    if set(axes[:2]) != {"omega0", "wob"} or len(points) < 2:
        return None
    wob, _ = _axis_values("wob", [p[0] for p in points], units)
    floor, _ = _axis_values("omega0", [p[1] for p in points], units)
    return (floor, wob) if axes[0] == "omega0" else (wob, floor)


def _draw_boundary(
    ax: Any,
    boundary: list[Segment],
    flags: np.ndarray,
    estimated: tuple[np.ndarray, np.ndarray] | None = None,
) -> None:
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D

    if boundary:
        ax.add_collection(LineCollection(boundary, colors="red", linewidths=2.5, zorder=3))
        label = "stick-slip boundary"
    else:
        label = "stick-slip in every cell" if flags.all() else "no stick-slip in any cell"
    handles = [Line2D([], [], color="red", linewidth=2.5 if boundary else 0.0)]
    labels = [label]
    if estimated is not None:
        ax.plot(*estimated, color="black", linestyle="--", linewidth=2.0, zorder=4)
        handles.append(Line2D([], [], color="black", linestyle="--", linewidth=2.0))
        labels.append("the controller's floor (its friction, at each WOB)")
    ax.legend(handles, labels, loc="upper right", fontsize=8, framealpha=0.8)
