"""The plant's public API: shapes, input validation, per-vehicle parameters, partial resets."""

import numpy as np
import pytest

from abs_env.road import SURFACES, FrictionMap, as_friction_map
from abs_env.vehicle import Vehicle, VehicleParams

TRUTH_KEYS = {"t", "x", "y", "psi", "vx", "vy", "r", "roll", "pitch", "omega", "slip", "slip_angle",
              "Fx", "Fy", "Fz", "brake_torque"}


def test_truth_keys_and_shapes():
    car = Vehicle(num_vehicles=3)
    car.reset(speed=[10.0, 20.0, 30.0], road=["dry_asphalt", "snow", 0.5])
    car.step(np.full((3, 4), 100.0), np.zeros(3))
    truth = car.truth
    assert TRUTH_KEYS <= set(truth)
    assert truth["vx"].shape == (3,) and truth["omega"].shape == (3, 4) and truth["steer"].shape == (3, 2)
    assert truth["t"] == pytest.approx([0.01] * 3)
    assert truth["mu"][1] == pytest.approx([SURFACES["snow"]] * 4)
    assert truth["mu"][2] == pytest.approx([0.5] * 4)


@pytest.mark.parametrize(
    "field, value",
    [("mass", -1.0), ("mass", float("nan")), ("wheel_radius", 5.0), ("brake_max_front", 0.0), ("lf", "1")],
)
def test_invalid_parameter_names_field_and_range(field, value):
    with pytest.raises(ValueError, match=field):
        VehicleParams(**{field: value})


def test_bad_inputs_raise_clear_errors():
    car = Vehicle(num_vehicles=2)
    car.reset(speed=10.0)
    with pytest.raises(ValueError, match="brake_torque"):
        car.step(np.full((2, 4), np.nan), np.zeros(2))
    with pytest.raises(ValueError, match="brake_torque must be >= 0"):
        car.step(np.full((2, 4), -1.0), np.zeros(2))
    with pytest.raises(ValueError, match="shape"):
        car.step(np.zeros((3, 4)), np.zeros(2))
    with pytest.raises(ValueError, match="steer"):
        car.step(np.zeros((2, 4)), np.full(2, 1.0))
    with pytest.raises(ValueError, match="substeps"):
        car.step(np.zeros((2, 4)), np.zeros(2), substeps=0)
    with pytest.raises(ValueError, match="speed"):
        car.reset(speed=-1.0)
    with pytest.raises(ValueError, match="valid surfaces"):
        car.reset(road="gravel")
    with pytest.raises(ValueError, match="valid"):
        Vehicle(tire="magic")
    with pytest.raises(ValueError, match="physics_dt"):
        Vehicle(physics_dt=0.1)
    with pytest.raises(ValueError, match="indices"):
        car.reset(indices=[5])


def test_brake_command_saturates_at_actuator_limit():
    car = Vehicle()
    car.reset(speed=20.0)
    for _ in range(100):
        car.step(np.full((1, 4), 1e5), 0.0)
    p = car.params
    assert car.truth["brake_torque"][0] == pytest.approx(p.brake_max)


def test_per_vehicle_params_and_partial_reset():
    heavy = VehicleParams.paper_sedan().replace(mass=1601.0)
    car = Vehicle(num_vehicles=2)
    car.reset(speed=20.0, params=[VehicleParams.paper_sedan(), heavy])
    assert car.truth["Fz"][1].sum() == pytest.approx(1601.0 * 9.81)
    for _ in range(50):
        car.step(np.full((2, 4), 500.0), np.zeros(2))
    moved = car.state[0].copy()
    car.reset(speed=5.0, indices=[1])
    assert np.array_equal(car.state[0], moved)  # untouched
    assert car.truth["vx"][1] == 5.0 and car.truth["t"][1] == 0.0
    assert car.vehicle_params[1] is heavy


def test_batched_vehicles_equal_single_vehicles():
    roads = ["dry_asphalt", FrictionMap.mu_jump("dry_asphalt", "snow", 10.0)]
    batch = Vehicle(num_vehicles=2)
    batch.reset(speed=25.0, road=roads)
    singles = [Vehicle() for _ in roads]
    for car, road in zip(singles, roads):
        car.reset(speed=25.0, road=road)
    for k in range(80):
        brake = np.array([[600.0 + k, 600.0, 300.0, 300.0], [900.0, 900.0 - k, 400.0, 400.0]])
        steer = np.array([0.01, -0.02])
        batch.step(brake, steer)
        for i, car in enumerate(singles):
            car.step(brake[i : i + 1], steer[i : i + 1])
    for i, car in enumerate(singles):
        assert np.array_equal(batch.state[i], car.state[0])


def test_friction_maps():
    jump = FrictionMap.mu_jump("dry_asphalt", "snow", 20.0)
    assert jump.surface_at(19.9, 0.0)[1] == pytest.approx(SURFACES["dry_asphalt"])
    assert jump.surface_at(20.0, 0.0)[1] == pytest.approx(SURFACES["snow"])
    split = FrictionMap.split("dry_asphalt", "ice")
    assert split.surface_at(0.0, 0.5)[1] == pytest.approx(SURFACES["dry_asphalt"])
    assert split.surface_at(0.0, -0.5)[1] == pytest.approx(SURFACES["ice"])
    timed = FrictionMap.time_change("dry_asphalt", "wet_asphalt", 1.0)
    assert timed.surface_at(0.0, 0.0, 0.99)[1] == pytest.approx(SURFACES["dry_asphalt"])
    assert timed.surface_at(0.0, 0.0, 1.0)[1] == pytest.approx(SURFACES["wet_asphalt"])
    patches = FrictionMap.patches("dry_asphalt", [(10, 20, -5, 0, "ice"), (15, 30, -5, 5, "snow")])
    assert patches.surface_at(12, -1)[1] == pytest.approx(SURFACES["ice"])
    assert patches.surface_at(16, -1)[1] == pytest.approx(SURFACES["snow"])  # later patch wins
    assert patches.surface_at(12, 1)[1] == pytest.approx(SURFACES["dry_asphalt"])
    assert as_friction_map(0.3).surface_at(0, 0) == (list(SURFACES).index("wet_cobblestone"), 0.3)
    with pytest.raises(ValueError, match="friction coefficient"):
        as_friction_map(5.0)
    with pytest.raises(ValueError, match="rule"):
        FrictionMap("dry_asphalt", (("circle", (0, 0, 0, 0), "snow"),))
