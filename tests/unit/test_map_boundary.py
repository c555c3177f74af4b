"""The stick-slip boundary on a map's heat maps: the cell edges between a cell with
stick-slip and a neighbour without, drawn on every panel, worked out here by hand."""

from __future__ import annotations

import numpy as np
import pytest

import hil.plots.runs
from hil.plots.maps import boundary_segments, cell_edges, plot_map


def test_cell_edges_lie_midway_and_half_a_step_beyond_the_ends():
    assert cell_edges(np.array([1.0, 2.0, 4.0])).tolist() == [0.5, 1.5, 3.0, 5.0]
    assert cell_edges(np.array([7.0])).tolist() == [6.5, 7.5]


def test_the_boundary_follows_the_cells_between_stick_slip_and_none():
    flags = np.array([[True, True], [False, True], [False, False]])  # flags[x, y]
    segments = boundary_segments(flags, np.array([0.0, 1.0, 2.0]), np.array([0.0, 10.0]))
    assert sorted(segments) == sorted(
        [
            ((0.5, -5.0), (0.5, 5.0)),  # x0 | x1 at y0
            ((1.5, 5.0), (1.5, 15.0)),  # x1 | x2 at y1
            ((0.5, 5.0), (1.5, 5.0)),  # y0 / y1 at x1
        ]
    )
    assert boundary_segments(np.ones((3, 2), bool), np.arange(3.0), np.arange(2.0)) == []


def _document(stick):
    speeds, wobs = [4.0, 8.0, 12.0], [50_000.0, 100_000.0]
    cells = [
        {
            "omega0": w0,
            "wob": wob,
            "stick_fraction": 0.3 if stick(w0, wob) else 0.0,
            "ssi": 1.2 if stick(w0, wob) else 0.05,
            "bit_speed_error": 0.01,
            "stick_slip": stick(w0, wob),
        }
        for w0 in speeds
        for wob in wobs
    ]
    return {"axes": {"omega0": speeds, "wob": wobs}, "cells": cells, "controller": "product"}


@pytest.mark.parametrize(
    ("stick", "label", "count"),
    [
        (lambda w0, wob: w0 < 6.0 or (w0 < 10.0 and wob > 60_000.0), "stick-slip boundary", 3),
        (lambda w0, wob: False, "no stick-slip in any cell", 0),
        (lambda w0, wob: True, "stick-slip in every cell", 0),
    ],
    ids=["a-boundary", "none", "all"],
)
def test_every_panel_draws_the_boundary_and_names_it(tmp_path, monkeypatch, stick, label, count):
    from matplotlib.collections import LineCollection

    figures = []
    monkeypatch.setattr(hil.plots.runs, "save_figure", lambda fig, path: figures.append(fig))
    written = plot_map(_document(stick), tmp_path)
    assert len(written) == len(figures) == 3
    for fig in figures:
        ax = fig.axes[0]
        lines = [c for c in ax.collections if isinstance(c, LineCollection)]
        assert sum(len(c.get_segments()) for c in lines) == count
        assert [t.get_text() for t in ax.get_legend().get_texts()] == [label]


def test_the_controllers_floor_is_drawn_where_the_map_has_speed_and_wob():
    from hil.plots.maps import _estimated
    from hil.studies.stick_slip_map import MapSpec, estimated_floor
    from hil.units import SI
    from rigkit.well import default_well

    well = default_well()
    w0 = well.weight_on_bit_n
    spec = MapSpec(controller="product", axes={"omega0": [2.0, 3.0], "wob": [0.7 * w0, w0]})
    points = estimated_floor(well, spec)
    assert [p[0] for p in points] == [0.7 * w0, w0]
    assert [round(p[1], 3) for p in points] == [2.508, 2.905]  # the floor's own figures
    document = {"axes": spec.axes, "estimated_floor": points}
    x, y = _estimated(document, ["omega0", "wob"], SI)
    assert list(x) == pytest.approx([2.508, 2.905], abs=1e-3) and list(y) == [0.7 * w0, w0]
    x, y = _estimated(document, ["wob", "omega0"], SI)
    assert list(x) == [0.7 * w0, w0]
    assert _estimated(document, ["omega0", "disturbance"], SI) is None
