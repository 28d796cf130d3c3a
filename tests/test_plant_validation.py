"""Physics validation of the 16-DOF truth plant against analytic results.

Each tolerance is derived in a comment from the neglected effects, not tuned to pass.
"""

from __future__ import annotations

import numpy as np
import pytest

from abs_env.metrics import stopping_distance
from abs_env.road import SURFACES, FrictionMap
from abs_env.vehicle import GRAVITY, Vehicle, VehicleParams, mechanical_energy, simulate
from abs_env.vehicle import layout as L

P = VehicleParams.paper_sedan()
AERO = 0.5 * P.air_density * P.drag_coefficient * P.frontal_area  # N s²/m²
V100 = 100 / 3.6
BRAKE_MAX = P.brake_max


def test_static_loads_and_no_drift():
    car = Vehicle(P)
    car.reset(speed=0.0)
    fz = car.truth["Fz"][0]
    assert fz.sum() == pytest.approx(P.mass * GRAVITY, rel=1e-12)
    assert fz[:2].sum() == pytest.approx(P.mass * GRAVITY * P.lr / P.wheelbase, rel=1e-12)  # 7553 N
    assert fz[:2].sum() == pytest.approx(7553, abs=1) and fz[2:].sum() == pytest.approx(5209, abs=1)
    s0 = car.state
    deriv = car.derivative()[0]
    velocity_rates = [L.U, L.V, L.W, L.P, L.Q, L.R, *range(L.ZUD, L.ZUD + 4), *range(L.OMEGA, L.OMEGA + 4)]
    assert np.abs(deriv[velocity_rates]).max() < 1e-6
    simulate(car, 2.0)
    s1 = car.state
    positions = [L.X, L.Y, L.Z, *range(L.ZU, L.ZU + 4)]
    assert np.abs(s1[0, positions] - s0[0, positions]).max() < 1e-4  # < 0.1 mm
    assert np.abs(car.derivative()[0, velocity_rates]).max() < 1e-6


def test_no_settling_transient_at_speed():
    """Rolling start at 100 km/h: body motion stays at the quasi-static response to coast-down drag."""
    car = Vehicle(P)
    car.reset(speed=V100)
    tr = simulate(car, 1.0)
    decel = (P.rolling_resistance * P.mass * GRAVITY + AERO * V100**2) / P.mass
    # quasi-static pitch for that deceleration: axle load change m a h / L over both axles' ride rates
    k_ride = 1.0 / (1.0 / P.spring_rear + 1.0 / P.tire_vertical_stiffness)
    pitch_qs = P.mass * decel * P.cg_height / P.wheelbase / k_ride / P.wheelbase
    assert np.abs(tr["pitch"]).max() < 2.0 * pitch_qs  # a step response overshoots at most 2x
    assert np.abs(tr["roll"]).max() == 0.0
    assert np.abs(tr["z"] - tr["z"][0]).max() < 1e-3  # heave below 1 mm


def test_symmetric_braking_gives_no_yaw_and_mirrored_steer_mirrors():
    car = Vehicle(P)
    car.reset(speed=V100)
    tr = simulate(car, 2.0, brake=np.full(4, 800.0), signals=("r", "vy", "roll", "y"))
    for k in ("r", "vy", "roll", "y"):
        assert np.abs(tr[k]).max() < 1e-9, k
    pair = Vehicle(P, num_vehicles=2)
    pair.reset(speed=20.0)
    tr = simulate(pair, 2.0, steer=np.array([0.03, -0.03]), brake=np.full(4, 300.0))
    for k in ("vy", "r", "roll", "y", "psi"):
        assert np.allclose(tr[k][:, 0], -tr[k][:, 1], rtol=1e-9, atol=1e-12), k
    for k in ("vx", "pitch", "x"):
        assert np.allclose(tr[k][:, 0], tr[k][:, 1], rtol=1e-9, atol=1e-12), k
    assert np.allclose(tr["Fz"][:, 0, [0, 2]], tr["Fz"][:, 1, [1, 3]], rtol=1e-9)


def test_steady_braking_load_transfer():
    """Axle load transfer m a h / L (quasi-static moment balance) within 3 %."""
    car = Vehicle(P)
    car.reset(speed=20.0)
    tr = simulate(car, 2.0, brake=np.full(4, 400.0))
    k = -1  # after 2 s: pitch mode (1.3 Hz, damping ratio ~0.3) has settled
    a = -tr["ax"][k, 0]
    transfer = tr["Fz"][k, 0, :2].sum() - P.static_wheel_loads[:2].sum()
    expected = P.mass * a * P.cg_height / P.wheelbase
    # neglected: aero drag at the CG (≤ 0.5 % of the braking force at ~12 m/s), pitch-rate coupling
    assert transfer == pytest.approx(expected, rel=0.03)
    assert tr["slip"][k, 0].max() < 0.1  # not locked: the deceleration is the tires' doing


def _steady_turn(params: VehicleParams, steers: np.ndarray, speed: float, duration: float = 6.0) -> dict:
    """Constant-speed steady cornering with a PI speed controller on the rear-wheel drive torque."""
    n = len(steers)
    car = Vehicle(params, num_vehicles=n)
    car.reset(speed=speed)
    integral = np.zeros(n)

    def drive(t, truth):
        err = speed - truth["vx"]
        integral[:] += err * 0.01
        torque = 3000.0 * err + 3000.0 * integral + 0.5 * AERO * speed**2 * P.wheel_radius
        out = np.zeros((n, 4))
        out[:, 2] = out[:, 3] = torque
        return out

    return simulate(car, duration, steer=steers, drive=drive, signals=("vx", "r", "ay", "Fz"))


def test_understeer_gradient_and_yaw_gain_match_bicycle():
    """Linear bicycle model with the tire's own cornering stiffness at static load.

    Rolling resistance is switched off: with lateral load transfer it makes a yaw moment
    (outer wheels roll harder) that the bicycle model does not have, and K = Wf/Cf - Wr/Cr is
    a small difference (17 % of Wf/Cf here), so a 0.7 % shift of the front share of lateral
    force would already move K by 4 %.
    """
    params = P.replace(rolling_resistance=0.0)
    car = Vehicle(params)
    car.reset()
    fz = P.static_wheel_loads
    _, c_alpha = car.tire.stiffness(fz, SURFACES["dry_asphalt"], 0)
    c_front, c_rear = 2 * c_alpha[0], 2 * c_alpha[2]
    w_front, w_rear = fz[:2].sum(), fz[2:].sum()
    k_bicycle = w_front / c_front - w_rear / c_rear  # rad per g
    steers = np.array([0.004, 0.008, 0.012])
    speed = 20.0
    tr = _steady_turn(params, steers, speed)
    u, r, ay = tr["vx"][-1], tr["r"][-1], tr["ay"][-1]
    assert np.abs(u - speed).max() < 0.01
    assert ay.max() < 0.3 * GRAVITY
    k_measured = np.polyfit(ay / GRAVITY, steers - P.wheelbase * r / u, 1)[0]
    # neglected at ay <= 0.15 g: lateral load transfer (second order in ay), slip-angle vs tan,
    # track-width kinematics, drive slip at the rear: together a few per cent of K
    assert k_measured == pytest.approx(k_bicycle, rel=0.10)
    gain = r / steers
    gain_bicycle = speed / (P.wheelbase + k_bicycle * speed**2 / GRAVITY)
    assert gain[0] == pytest.approx(gain_bicycle, rel=0.05)


def _locked_stop(surfaces: list[str], tire: str = "sti"):
    car = Vehicle(P, tire=tire, num_vehicles=len(surfaces))
    car.reset(speed=V100, road=surfaces)
    tr = simulate(car, 90.0, brake=BRAKE_MAX, until_stopped=0.1, signals=("vx", "slip", "distance"))
    return car, tr


def _distance_with_drag(v0: float, mu: float) -> float:
    """Stopping distance for m v dv/dx = -(mu m g + c v²): (m / 2c) ln(1 + c v0² / (mu m g))."""
    m = P.mass
    return m / (2 * AERO) * np.log(1 + AERO * v0**2 / (mu * m * GRAVITY))


@pytest.mark.parametrize("tire", ["sti", "pac2002", "burckhardt", "dugoff"])
def test_locked_wheel_stops_match_sliding_friction(tire):
    """From the moment all four wheels are locked, the stop follows v²/(2 mu_slide g) (+ drag).

    Measuring from lock accounts for the actuator delay and the wheel spin-down. The 3 %
    allows for the pitch transient and relaxation-length lag at lock-up; wheel inertia
    plays no part once the wheels are stopped.
    """
    names = list(SURFACES)
    car, tr = _locked_stop(names, tire)
    for i, name in enumerate(names):
        locked = np.flatnonzero((tr["slip"][:, i] > 0.99).all(axis=1))
        assert locked.size, name
        k = int(locked[0])
        v_lock = tr["vx"][k, i]
        mu_slide = car.tire.slide_mu(P.static_wheel_loads[0], SURFACES[name], i)
        measured = stopping_distance(tr["distance"][:, i], tr["vx"][:, i], onset=k)
        assert measured == pytest.approx(_distance_with_drag(v_lock, mu_slide), rel=0.03), name


def test_peak_slip_oracle_never_beats_peak_friction_bound():
    """Truth-fed slip control at each wheel's peak slip: distance >= the peak-mu bound, and close to it."""
    names = ["dry_asphalt", "wet_asphalt", "snow"]
    n = len(names)
    car = Vehicle(P, num_vehicles=n)
    car.reset(speed=V100, road=names)
    fz = P.static_wheel_loads
    surf = np.array([list(SURFACES).index(s) for s in names])
    mu = np.array([SURFACES[s] for s in names])
    kappa_peak, mu_peak = car.tire.peak(fz[None, :], mu[:, None], surf[:, None])
    target = -kappa_peak  # positive braking slip

    def brake(t, truth):
        # wheel-dynamics inversion: hold the torque that balances the tire, plus slip feedback
        error = target - truth["slip"]
        return np.clip(P.wheel_radius * truth["Fx"] + 4000.0 * error, 0.0, BRAKE_MAX)

    tr = simulate(car, 60.0, brake=brake, control_dt=0.001, until_stopped=0.1, signals=("vx", "distance"))
    for i, name in enumerate(names):
        measured = stopping_distance(tr["distance"][:, i], tr["vx"][:, i])
        # best case: every wheel at the highest peak mu over the loads seen in braking, plus drag
        loads = np.linspace(0.3, 1.6, 27) * fz[0]
        best_mu = car.tire.peak(loads, mu[i], surf[i])[1].max()
        bound = _distance_with_drag(V100, best_mu)
        assert measured >= bound, name
        assert measured <= 1.25 * bound, name  # the oracle is a good one: the bound is nearly reached


def test_coast_down_matches_resistance_law():
    """(m + Σ Iw/Rw²) v̇ = -(fr m g + ½ ρ Cd A v²): the wheels' spin energy coasts down with the car."""
    car = Vehicle(P)
    car.reset(speed=30.0)
    tr = simulate(car, 10.0, signals=("vx", "ax"))
    v = tr["vx"][50:, 0]
    predicted = -(P.rolling_resistance * P.mass * GRAVITY + AERO * v**2) / (P.mass + P.rotating_mass)
    # residual effects: free-rolling slip (~1e-3) and load-transfer oscillation of the first 0.5 s
    assert np.allclose(tr["ax"][50:, 0], predicted, rtol=0.02)


def test_energy_budget_closes_in_braking_in_turn():
    car = Vehicle(P)
    car.reset(speed=20.0)

    def steer(t, truth):
        return np.array([min(t / 0.5, 1.0) * 0.03])

    def brake(t, truth):
        return np.full((1, 4), 600.0 if t >= 1.5 else 0.0)

    e0 = mechanical_energy(car.state, P)
    simulate(car, 8.0, brake=brake, steer=steer, until_stopped=0.1)
    e1 = mechanical_energy(car.state, P)
    budget = e1["kinetic"] + e1["potential"] + e1["dissipated"] - e1["drive_work"]
    start = e0["kinetic"] + e0["potential"]
    # the horizontal-to-pitch/roll coupling and the roll-centre jacking forces are not work-
    # conjugate (small-angle model): their work is of order F h Δθ ≈ 10 kN · 0.5 m · 0.05 rad
    assert abs(budget - start)[0] < 0.01 * e0["kinetic"][0]
    assert e1["dissipated"][0] > 0.95 * e0["kinetic"][0]


def test_halving_the_step_changes_stopping_distance_by_less_than_a_centimetre():
    distances = []
    for dt in (1e-3, 5e-4):
        car = Vehicle(P, physics_dt=dt)
        car.reset(speed=80 / 3.6)
        tr = simulate(car, 20.0, brake=np.full(4, 700.0), control_dt=0.01, until_stopped=0.1, signals=("vx", "distance"))
        distances.append(stopping_distance(tr["distance"][:, 0], tr["vx"][:, 0]))
    assert abs(distances[0] - distances[1]) < 0.01


def test_rk4_agrees_with_radau_reference():
    from scipy.integrate import solve_ivp

    car = Vehicle(P)
    car.reset(speed=20.0)
    s0 = car.state[0]
    car.step(np.full(4, 600.0), 0.03, substeps=1)  # sets the inputs that the reference holds
    car.set_state(s0[None, :])
    ref = solve_ivp(lambda t, y: car.derivative(y[None, :])[0], (0.0, 1.5), s0, method="Radau", rtol=1e-9, atol=1e-9)
    assert ref.success
    car.set_state(s0[None, :])
    car.step(np.full(4, 600.0), 0.03, substeps=1500)
    got = car.state[0]
    want = ref.y[:, -1]
    for idx in (L.X, L.Y, L.U, L.V, L.R, L.OMEGA, L.OMEGA + 2, L.PITCH, L.ROLL, L.ZU):
        assert got[idx] == pytest.approx(want[idx], rel=1e-5, abs=1e-6), idx


def test_standstill_hold_without_creep_or_chatter():
    car = Vehicle(P)
    car.reset(speed=15.0)
    tr = simulate(car, 8.0, brake=np.full(4, 800.0), control_dt=0.001,
                  signals=("t", "vx", "x", "omega", "brake_torque_applied"))
    vx = tr["vx"][:, 0]
    assert np.isfinite(vx).all()
    assert vx.min() >= -1e-6
    stopped = np.flatnonzero(vx == 0.0)
    assert stopped.size and tr["t"][stopped[0], 0] < 4.5
    hold = slice(stopped[0], None)
    assert tr["t"][-1, 0] - tr["t"][stopped[0], 0] >= 3.0
    assert np.abs(vx[hold]).max() < 1e-3
    assert np.ptp(tr["x"][hold, 0]) < 1e-3
    assert (tr["omega"][hold] == 0.0).all()
    torque = tr["brake_torque_applied"][hold, 0]
    assert np.abs(np.diff(torque, axis=0)).max() < 1e-6  # no chatter: the holding torque is constant

    rest = Vehicle(P)
    rest.reset(speed=0.0)
    before = rest.state
    simulate(rest, 3.0)
    after = rest.state
    assert np.array_equal(before[0, [L.X, L.Y, L.U, L.V, L.R]], after[0, [L.X, L.Y, L.U, L.V, L.R]])


def test_split_mu_braking_yaws_towards_high_mu_side():
    car = Vehicle(P)
    car.reset(speed=V100, road=FrictionMap.split("dry_asphalt", "snow"))
    tr = simulate(car, 0.5, brake=np.array([1200.0, 1200.0, 600.0, 600.0]), signals=("r", "psi", "Fx"))
    assert (tr["Fx"][10:, 0, 0] > tr["Fx"][10:, 0, 1]).all()  # left wheel on dry asphalt retards more
    assert (tr["r"][10:, 0] > 0.0).all() and tr["psi"][-1, 0] > 0.0  # so the car yaws left


def test_lift_off_gives_zero_load_and_zero_tire_force():
    car = Vehicle(P)
    car.reset(speed=20.0)
    s = car.state
    s[0, L.ZU] = P.tire_unloaded_radius + 0.02  # front-left wheel in the air
    s[0, L.ZUD] = 0.2
    car.set_state(s)
    airborne = 0
    for _ in range(200):
        car.step(np.full(4, 300.0), 0.0, substeps=1)
        tr = car.truth
        assert np.isfinite(car.state).all()
        assert (tr["Fz"] >= 0.0).all()
        if car.state[0, L.ZU] > P.tire_unloaded_radius:
            airborne += 1
            assert tr["Fz"][0, 0] == 0.0 and tr["Fx"][0, 0] == 0.0 and tr["Fy"][0, 0] == 0.0
    assert airborne > 5
    assert car.truth["Fz"][0, 0] > 0.0  # back on the ground
