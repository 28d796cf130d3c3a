"""SPEC §8: no controller stops shorter than the perfect ABS under the same driver (efficiency <= 1.01,
the 1 % for load transfer) on any named scenario or on 20 `random` draws, estimator-fed."""

import pytest

from abs_env.scenarios import REGISTRY
from agents.controllers import CONTROLLERS
from agents.harness import run_cell

FIXED = [name for name in REGISTRY if name not in ("paper", "random")]  # `paper` releases the brake: no stop


@pytest.mark.slow
@pytest.mark.parametrize("controller", list(CONTROLLERS))
def test_efficiency_is_at_most_one(controller):
    worst = []
    for scenario, seeds in [(name, [0]) for name in FIXED] + [("random", list(range(20)))]:
        rows, _ = run_cell(controller, "srekf", "estimated", scenario, seeds)
        worst += [(row["efficiency"], scenario, row["seed"]) for row in rows]
    assert max(worst)[0] <= 1.01, max(worst)
