"""A growing count is said at 1, 10, 100, ... and once where it jumps past one."""

from __future__ import annotations

from rigkit.events import DecadeReport


def test_a_count_rising_by_one_is_said_at_each_power_of_ten():
    report = DecadeReport()
    said = [n for n in range(0, 1_001) if report.due(n)]
    assert said == [1, 10, 100, 1000]


def test_a_count_that_jumps_past_a_power_is_said_once_at_the_jump():
    report = DecadeReport()
    said = [n for n in (0, 5, 7, 12, 15, 99, 250, 251, 4_000) if report.due(n)]
    assert said == [5, 12, 250, 4_000]
