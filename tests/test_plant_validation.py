"""Physics validation of the truth plant: every check of ``abs_env.validation`` must pass.

The checks, their analytic references and the derivation of each tolerance live in
``abs_env/validation.py`` so that ``abs-env validate`` prints the same numbers.
"""

import pytest

from abs_env import validation
from abs_env.tires import TIRE_MODELS

CHECKS = [name for name in validation.CHECKS if name != "locked_stops"]


def _assert_all(checks):
    assert checks
    failed = [c for c in checks if not c.passed]
    assert not failed, "\n".join(c.row() for c in failed)


@pytest.mark.parametrize("name", CHECKS)
def test_plant_physics(name):
    _assert_all(validation.CHECKS[name]())


@pytest.mark.parametrize("tire", TIRE_MODELS)
def test_locked_wheel_stops(tire):
    _assert_all(validation.locked_wheel_stops(tire))


def test_a_wrong_expectation_fails():
    """The checker itself can fail: a 10 % error against a 3 % band is reported."""
    assert not validation.Check("x", 1.10, 1.0, 0.03, "rel").passed
    assert not validation.Check("x", float("nan"), 1.0, 0.03, "rel").passed
    assert not validation.Check("x", 2.0, 1.0, 0, "max").passed
