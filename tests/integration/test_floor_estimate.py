"""The floor the controller shows against the linear slope criterion on the plant's own
friction (hil.studies.floor_check): the law told the nominal well and no WOB reading."""

from __future__ import annotations

import pytest

from hil.studies.floor_check import check


@pytest.mark.parametrize("case", ["nominal", "wob0.7", "wob1.3", "fric_steep"])
def test_the_floor_shown_is_within_10_percent_of_the_true_one(case):
    result = check(case)
    assert abs(result.error) <= 0.10, result
    # another shape shows in the friction measured; a WOB change only in its level
    assert result.identified is (case == "fric_steep")


def test_a_weakening_spent_below_every_speed_seen_is_not_shown_too_low():
    result = check("fric_flat")  # the Stribeck drop is over below 3.5 rad/s
    assert result.estimate > result.true_floor
