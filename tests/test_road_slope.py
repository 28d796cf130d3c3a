"""Road grade and bank: their checks, the friction map that carries them, and the scenario fields."""

import pytest

from abs_env.road import FrictionMap
from abs_env.scenarios import Scenario


@pytest.mark.parametrize("field", ["grade", "bank"])
@pytest.mark.parametrize("value", [0.6, -0.51, float("nan"), "0.1", True])
def test_a_slope_out_of_range_or_not_a_number_is_refused_by_name(field, value):
    with pytest.raises(ValueError, match=field):
        Scenario("s", "slope", 20.0, "dry_asphalt", duration=5.0, **{field: value})
    with pytest.raises(ValueError, match=field):
        FrictionMap("dry_asphalt", **{field: value})


def test_a_slope_is_set_in_one_place_and_carried_to_the_friction_map():
    s = Scenario("s", "downhill", 20.0, "snow", duration=5.0, grade=-0.1, bank=0.02)
    assert (s.friction_map.grade, s.friction_map.bank) == (-0.1, 0.02)
    assert "grade -0.1 rad, bank 0.02 rad" in s.friction_map.describe()
    with pytest.raises(ValueError, match="one place"):
        Scenario("s", "twice", 20.0, FrictionMap("snow", grade=0.1), duration=5.0, grade=-0.1)
    with pytest.raises(ValueError, match="grade"):
        FrictionMap("snow", (("x_ge", (1.0, 0, 0, 0), "ice", 0.7, 0.0),))


@pytest.mark.parametrize("rise", [-0.1, 0.1])
def test_a_truth_fed_slip_controller_on_a_grade_stays_within_the_ideal_stop(rise):
    """The ideal stop takes the slope as the plant does: truth-fed pi_slip on a 10 % grade stops
    with efficiency at most 1.01 (the bound of every named scenario) and close to it."""
    import math

    from agents.controllers import make_controller
    from agents.rollout import run_episodes

    scenario = Scenario("grade", "dry, 90 km/h, on a grade", 25.0, "dry_asphalt", duration=8.0, grade=math.atan(rise))
    m = run_episodes(make_controller("pi_slip"), scenario, [0], "srekf", "true")[0]
    assert m["stopped"] == 1.0 and m["lock_time"] == 0.0
    assert 0.9 < m["efficiency"] <= 1.01
