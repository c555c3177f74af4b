"""Reading a drilling log: units, ``--map``, the formats, and the bad logs refused."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hil.calibration.channels import ChannelMap, LogError, split_column, unit_factor
from hil.calibration.drill_log import load_log
from hil.calibration.log_export import write_csv, write_log
from hil.calibration.synthetic import Defects, synthetic_log


@pytest.fixture(scope="module")
def short_log(well):
    return synthetic_log(well, 10.0, 12.0, 200.0, Defects(), seed=3)


@pytest.mark.parametrize(
    ("unit", "channel", "factor"),
    [
        ("rpm", "bit_speed", 2 * math.pi / 60),
        ("rad_s", "bit_speed", 1.0),
        ("kN.m", "torque_on_bit", 1e3),
        ("ft lbf", "surface_torque", 1.3558179483314004),
        ("klbf", "wob", 4448.2216152605),
        ("ms", "time", 1e-3),
        ("N", "wob", 1.0),
    ],
)
def test_units_convert_to_si(unit, channel, factor):
    assert unit_factor(unit, channel) == pytest.approx(factor)


def test_a_unit_of_another_kind_is_refused_naming_the_kinds_units():
    with pytest.raises(LogError, match=r"bit_speed: cannot read the unit 'N m' .*rad/s, rpm"):
        unit_factor("N m", "bit_speed")


def test_column_names_carry_their_units():
    assert split_column("bit_speed_rpm", "bit_speed") == "rpm"
    assert split_column("t [ms]", "time") == "ms"
    assert split_column("torque_on_bit (kN m)", "torque_on_bit") == "kN m"
    assert split_column("bit_speed", "bit_speed") is None
    assert split_column("surface_speed_rad_s", "bit_speed") is None


def test_map_specs_parse_and_refuse():
    assert ChannelMap.parse("bit_speed=RPM_BIT:rpm") == ChannelMap("bit_speed", "RPM_BIT", "rpm")
    assert ChannelMap.parse("time=plant/t") == ChannelMap("time", "plant/t", None)
    with pytest.raises(LogError, match="unknown channel 'speed'"):
        ChannelMap.parse("speed=x")
    with pytest.raises(LogError, match="expected CHANNEL=COLUMN"):
        ChannelMap.parse("bit_speed")
    with pytest.raises(LogError, match="cannot read the unit 'furlong'"):
        ChannelMap.parse("bit_speed=x:furlong")


@pytest.mark.parametrize("suffix", [".csv", ".mat", ".las", ".rrd", ".asc", ".blf"])
def test_every_format_reads_back_the_log_it_was_written_as(short_log, tmp_path, suffix):
    path = tmp_path / f"log{suffix}"
    write_log(short_log, path) if suffix != ".csv" else write_csv(short_log, path, digits=17)
    log = load_log(path)
    np.testing.assert_allclose(log.t, short_log["time"], atol=1e-9)
    expected = {
        ".rrd": {"bit_speed", "surface_speed", "surface_torque", "torque_on_bit"},
        ".asc": {"bit_speed", "torque_on_bit", "wob"},
        ".blf": {"bit_speed", "torque_on_bit", "wob"},
    }.get(suffix, {"bit_speed", "surface_speed", "surface_torque", "torque_on_bit", "wob"})
    assert set(log.channels) == expected
    resolution = {"bit_speed": 0.0025, "torque_on_bit": 0.5, "wob": 5.0}  # the DBC's steps / 2
    for channel, values in log.channels.items():
        tolerance = resolution[channel] + 1e-6 if suffix in (".asc", ".blf") else 1e-9
        np.testing.assert_allclose(values, short_log[channel], atol=tolerance, rtol=0)


def test_map_renames_and_converts_a_foreign_column(short_log, tmp_path):
    path = tmp_path / "rig.csv"
    rpm = short_log["bit_speed"] * 60 / (2 * math.pi)
    text = "Time,RPM_BIT,TOB\n" + "".join(
        f"{float(t) * 1e3!r},{float(r)!r},{float(q) / 1e3!r}\n"
        for t, r, q in zip(short_log["time"], rpm, short_log["torque_on_bit"], strict=True)
    )
    path.write_text(text)
    log = load_log(
        path,
        [
            ChannelMap.parse(m)
            for m in ("time=Time:ms", "bit_speed=RPM_BIT:rpm", "torque_on_bit=TOB:kN m")
        ],
    )
    np.testing.assert_allclose(log.channels["bit_speed"], short_log["bit_speed"], rtol=1e-12)
    np.testing.assert_allclose(log.t, short_log["time"], rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "t_s,bit_speed_rad_s\n" + "".join(f"{t},1\n" for t in [*range(60), 5]),
            "time: not increasing at row 60",
        ),
        ("t_s,bit_speed\n" + "".join(f"{t},1\n" for t in range(60)), "does not say its unit"),
        (
            "t_s,bit_speed_rad_s\n" + "".join(f"{t},1\n" for t in range(10)),
            "10 samples; a log needs at least 50",
        ),
        ("x,y\n" + "".join(f"{t},1\n" for t in range(60)), "no channel found"),
        ("bit_speed_rad_s\n" + "".join("1\n" for t in range(60)), "no time column"),
    ],
)
def test_bad_logs_are_refused_saying_why(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(LogError, match=message):
        load_log(path)


def test_an_unknown_format_or_a_missing_file_is_refused(tmp_path):
    with pytest.raises(LogError, match=r"unknown log format '\.xlsx'"):
        load_log(tmp_path / "log.xlsx")
    with pytest.raises(LogError, match="no such log file"):
        load_log(tmp_path / "log.csv")
