"""Physics validation of the 16-DOF truth plant against analytic results.

``abs-env validate`` (or ``python -m abs_env.validation``) runs every check and prints a
table of measured values, expected values and tolerances; the test suite asserts the same
checks. Each tolerance is derived in the check's docstring from the effects the analytic
result neglects, not tuned to pass.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from typing import Callable

import numpy as np
from tqdm import tqdm

from abs_env.metrics import stopping_distance
from abs_env.road import SURFACES, FrictionMap
from abs_env.tires import TIRE_MODELS, get_tire
from abs_env.tires.surfaces import SURFACE_NAMES
from abs_env.vehicle import GRAVITY, Vehicle, VehicleParams, mechanical_energy, simulate
from abs_env.vehicle import layout as L

P = VehicleParams.paper_sedan()
AERO = 0.5 * P.air_density * P.drag_coefficient * P.frontal_area  # N s²/m²
V100 = 100 / 3.6  # m/s


@dataclass(frozen=True)
class Check:
    """One validated quantity. kind: 'rel' |m/e - 1| <= tol, 'abs' |m - e| <= tol, 'max' m <= e, 'min' m >= e."""

    name: str
    measured: float
    expected: float
    tolerance: float
    kind: str
    unit: str = ""

    @property
    def passed(self) -> bool:
        m, e, tol = self.measured, self.expected, self.tolerance
        if not np.isfinite(m):
            return False
        if self.kind == "rel":
            return abs(m / e - 1.0) <= tol
        if self.kind == "abs":
            return abs(m - e) <= tol
        if self.kind == "max":
            return m <= e
        return m >= e

    def row(self) -> str:
        """One Markdown table row (bars in names escaped)."""
        rel = f"±{self.tolerance:.0%}" if self.tolerance >= 1e-3 else f"±{self.tolerance:.0e} of"
        crit = {"rel": rel, "abs": f"±{self.tolerance:.3g}", "max": "≤", "min": "≥"}[self.kind]
        name = self.name.replace("|", "\\|")
        return f"| {name} | {self.measured:.6g} | {crit} {self.expected:.6g} {self.unit} | {'pass' if self.passed else 'FAIL'} |"


def _distance_with_drag(v0: float, mu: float, grade: float = 0.0) -> float:
    """Stop from v0 under m v dv/dx = -(m a + c v²), a = g (mu cos γ + sin γ) on a grade γ (rad):
    (m / 2c) ln(1 + c v0² / (m a)), m."""
    a = GRAVITY * (mu * np.cos(grade) + np.sin(grade))
    return P.mass / (2 * AERO) * np.log(1 + AERO * v0**2 / (P.mass * a))


def _lock_index(slip: np.ndarray) -> int:
    """First sample at which all four wheels of one vehicle's slip trace (T, 4) are locked (the last
    sample if they never are)."""
    locked = np.flatnonzero((slip > 0.99).all(axis=1))
    return int(locked[0]) if locked.size else len(slip) - 1


def static_equilibrium() -> list[Check]:
    """Loads from the moment balance; at rest every rate stays at round-off level for 2 s."""
    car = Vehicle(P)
    car.reset(speed=0.0)
    fz = car.truth["Fz"][0]
    rates = [L.U, L.V, L.W, L.P, L.Q, L.R, *range(L.ZUD, L.ZUD + 4), *range(L.OMEGA, L.OMEGA + 4)]
    positions = [L.X, L.Y, L.Z, *range(L.ZU, L.ZU + 4)]
    s0 = car.state
    simulate(car, 2.0)
    return [
        Check("static: sum Fz = m g", fz.sum(), P.mass * GRAVITY, 1e-12, "rel", "N"),
        Check("static: front axle load", fz[:2].sum(), 7553.0, 1.0, "abs", "N"),
        Check("static: rear axle load", fz[2:].sum(), 5209.0, 1.0, "abs", "N"),
        Check("static: drift over 2 s", np.abs(car.state[0, positions] - s0[0, positions]).max(), 1e-4, 0, "max", "m"),
        Check("static: largest acceleration after 2 s", np.abs(car.derivative()[0, rates]).max(), 1e-6, 0, "max", "m/s²"),
    ]


def rolling_start() -> list[Check]:
    """At 100 km/h the body only answers the coast-down deceleration: pitch at most twice its quasi-static value."""
    car = Vehicle(P)
    car.reset(speed=V100)
    tr = simulate(car, 1.0, signals=("pitch", "roll", "z"))
    decel = (P.rolling_resistance * P.mass * GRAVITY + AERO * V100**2) / P.mass
    k_ride = 1.0 / (1.0 / P.spring_rear + 1.0 / P.tire_vertical_stiffness)
    pitch_qs = P.mass * decel * P.cg_height / P.wheelbase / k_ride / P.wheelbase
    return [
        Check("rolling start: peak |pitch| in 1 s (2x quasi-static)", np.abs(tr["pitch"]).max(), 2 * pitch_qs, 0, "max", "rad"),
        Check("rolling start: heave in 1 s", np.ptp(tr["z"]), 1e-3, 0, "max", "m"),
    ]


def symmetry() -> list[Check]:
    """Symmetric braking: exactly no yaw, lateral motion or roll; ±steer: mirrored responses."""
    car = Vehicle(P)
    car.reset(speed=V100)
    tr = simulate(car, 2.0, brake=np.full(4, 800.0), signals=("r", "vy", "roll"))
    pair = Vehicle(P, num_vehicles=2)
    pair.reset(speed=20.0)
    tm = simulate(pair, 2.0, steer=np.array([0.03, -0.03]), brake=np.full(4, 300.0), signals=("vy", "r", "roll", "y", "vx"))
    mirror = max(np.abs(tm[k][:, 0] + tm[k][:, 1]).max() / np.abs(tm[k]).max() for k in ("vy", "r", "roll", "y"))
    return [
        Check("symmetric braking: max |r|, |vy|, |roll|", max(np.abs(tr[k]).max() for k in tr), 1e-9, 0, "max"),
        Check("mirrored steer: relative mirror error", mirror, 1e-9, 0, "max"),
    ]


def braking_load_transfer() -> list[Check]:
    """Steady braking: axle load transfer (m a h + ms g hs θ) / L within 3 % (aero at the CG ≤ 0.5 %
    of the braking force). The second term, 5 % of the first, is the sprung mass leaning forward by
    hs θ as it pitches by θ (the measured angle; its closed form is ``body_angles``)."""
    car = Vehicle(P)
    car.reset(speed=20.0)
    tr = simulate(car, 2.0, brake=np.full(4, 400.0), signals=("ax", "Fz", "pitch"))
    a, pitch = -tr["ax"][-1, 0], tr["pitch"][-1, 0]
    transfer = tr["Fz"][-1, 0, :2].sum() - P.static_wheel_loads[:2].sum()
    expected = (P.mass * a * P.cg_height + P.sprung_mass * GRAVITY * P.sprung_cg_height * pitch) / P.wheelbase
    return [Check("steady braking: front axle load transfer", transfer, expected, 0.03, "rel", "N")]


def _steady_circles(steers: np.ndarray, speed: float = 20.0) -> tuple[Vehicle, dict[str, np.ndarray]]:
    """Constant-speed circles, one vehicle per steer angle [rad], after 6 s (PI speed control on
    equal rear drive torques; rolling resistance off): the car and its traces."""
    n = len(steers)
    car = Vehicle(P.replace(rolling_resistance=0.0), num_vehicles=n)
    car.reset(speed=speed)
    integral = np.zeros(n)

    def drive(t, truth):
        err = speed - truth["vx"]
        integral[:] += err * 0.01
        torque = 3000.0 * (err + integral) + 0.5 * AERO * speed**2 * P.wheel_radius
        out = np.zeros((n, 4))
        out[:, 2:] = torque[:, None]
        return out

    return car, simulate(car, 6.0, steer=steers, drive=drive, signals=("vx", "r", "ay", "roll"))


def _corner_rates() -> np.ndarray:
    """Suspension spring in series with the tire, per corner (fl, fr, rl, rr), N/m."""
    ks = np.array([P.spring_front] * 2 + [P.spring_rear] * 2)
    return ks * P.tire_vertical_stiffness / (ks + P.tire_vertical_stiffness)


def body_angles() -> list[Check]:
    """Steady pitch in braking and steady roll on a circle against the closed forms with gravity.

    Pitch (400 N m per wheel from 20 m/s, at 2 s): the body's pitch moment
    M = hs (ms a - F_aero) + Rw a Σm_u (tire forces reach the body at ground level, the unsprung
    masses' inertia at the wheel centres) is carried by the corner rates k' (spring in series
    with tire) about their centre, K = Σ k' (x - x̄)², less the gravity moment of the leaning body:
    θ = M / (K - ms g hs). Roll (20 m/s, δ = 0.012 rad, ay ≈ 0.2 g): per axle the sprung share of the
    lateral force F = m ay l_other / L - m_u ay acts hs - hrc above the roll centre; the springs
    (k/2 + K_arb/(2t)²) e, e = 1 / (1 + (k + K_arb/(2t²))/kt) for the tires in series, and the
    tires' extra tilt from the geometric load transfer T = (Fy hrc + m_u ay (Rw - hrc)) / 2t give
    φ = [Σ (hs - hrc) F + Σ 4 t c e T / kt] / [Σ 4 t² c e - Σ (hs - hrc) W], W the axle's sprung load.
    Both are exact for the small-angle model in a steady state; what they neglect (heave changing
    hs by millimetres, the decaying pitch oscillation, the drive and steer components of the
    forces, the front/rear split of the sprung load shifting by the aero pitch moment) is under
    0.5 % each, so 3 %. The gravity terms themselves are 5 % (pitch) and 8 % (roll) of the angles.
    """
    ms, hs, rw = P.sprung_mass, P.sprung_cg_height, P.wheel_radius
    mu = P.unsprung_masses
    car = Vehicle(P)
    car.reset(speed=20.0)
    tr = simulate(car, 2.0, brake=np.full(4, 400.0), signals=("ax", "vx", "pitch"))
    a, u = -tr["ax"][-1, 0], tr["vx"][-1, 0]
    k = _corner_rates()
    xr = P.corner_x - P.sprung_cg_x
    x_bar = (k * xr).sum() / k.sum()
    k_pitch = (k * (xr - x_bar) ** 2).sum()
    moment = hs * (ms * a - AERO * u * u) + rw * a * mu.sum()
    pitch = moment / (k_pitch - ms * GRAVITY * hs)

    _, tc = _steady_circles(np.array([0.012]))
    ay = tc["ay"][-1, 0]
    lengths = {0: P.lr, 1: P.lf}
    w_sprung = P.static_wheel_loads - mu * GRAVITY
    num = den_springs = den_gravity = 0.0
    for axle, (t, ks, k_arb, hrc) in enumerate(((P.half_track_front, P.spring_front, P.antiroll_front, P.roll_centre_front),
                                               (P.half_track_rear, P.spring_rear, P.antiroll_rear, P.roll_centre_rear))):
        m_u = mu[2 * axle:2 * axle + 2].sum()
        fy = P.mass * ay * lengths[axle] / P.wheelbase
        transfer = (fy * hrc + m_u * ay * (rw - hrc)) / (2 * t)
        c = ks / 2 + k_arb / (4 * t * t)
        e = 1.0 / (1.0 + 2 * c / P.tire_vertical_stiffness)
        num += (hs - hrc) * (fy - m_u * ay) + 4 * t * c * e * transfer / P.tire_vertical_stiffness
        den_springs += 4 * t * t * c * e
        den_gravity += (hs - hrc) * w_sprung[2 * axle:2 * axle + 2].sum()
    roll = num / (den_springs - den_gravity)
    return [
        Check("steady braking: pitch angle (gravity moment included)", tr["pitch"][-1, 0], pitch, 0.03, "rel", "rad"),
        Check("steady circle: roll angle (gravity moment included)", tc["roll"][-1, 0], roll, 0.03, "rel", "rad"),
    ]


def steady_cornering() -> list[Check]:
    """Constant-speed steady circles (20 m/s, ay ≤ 0.15 g) against the linear bicycle model.

    K = Wf/Cf - Wr/Cr with the tire's own cornering stiffness at static load; K is a small
    difference (17 % of Wf/Cf), so the 10 % band is about 2 % of either axle's slip angle:
    lateral load transfer and the tan/angle difference stay well inside. Rolling resistance is
    off: with load transfer it yaws the car (outer wheels roll harder), a moment the bicycle lacks.
    """
    steers = np.array([0.004, 0.008, 0.012])
    speed = 20.0
    car, tr = _steady_circles(steers, speed)
    u, r, ay = tr["vx"][-1], tr["r"][-1], tr["ay"][-1]
    fz = P.static_wheel_loads
    _, c_alpha = car.tire.stiffness(fz, SURFACES["dry_asphalt"], 0)
    k_bicycle = fz[:2].sum() / (2 * c_alpha[0]) - fz[2:].sum() / (2 * c_alpha[2])
    k_measured = np.polyfit(ay / GRAVITY, steers - P.wheelbase * r / u, 1)[0]
    gain_bicycle = speed / (P.wheelbase + k_bicycle * speed**2 / GRAVITY)
    return [
        Check("cornering: understeer gradient K", k_measured, k_bicycle, 0.10, "rel", "rad/g"),
        Check("cornering: yaw-rate gain r/δ", r[0] / steers[0], gain_bicycle, 0.05, "rel", "1/s"),
        Check("cornering: largest ay", ay.max() / GRAVITY, 0.3, 0, "max", "g"),
    ]


def locked_wheel_stops(tire: str = "sti") -> list[Check]:
    """100 km/h, brakes at their maximum: from the moment all four wheels are locked the stop
    follows v²/(2 mu_slide g) (+ drag) within 3 %.

    Measuring from lock removes the actuator delay and the wheel spin-down (the paper's wheel
    inertia of 4.07 kg m² takes ~0.4 s to stop on dry asphalt); the 3 % allows for the pitch
    transient and relaxation lag at lock-up. Locked wheels carry no rolling resistance.
    """
    names = list(SURFACES)
    car = Vehicle(P, tire=tire, num_vehicles=len(names))
    car.reset(speed=V100, road=names)
    tr = simulate(car, 90.0, brake=P.brake_max, until_stopped=0.1, signals=("vx", "slip", "distance"))
    checks = []
    for i, name in enumerate(names):
        k = _lock_index(tr["slip"][:, i])
        mu_slide = car.tire.slide_mu(P.static_wheel_loads[0], SURFACES[name], i)
        measured = stopping_distance(tr["distance"][:, i], tr["vx"][:, i], onset=k)
        checks.append(Check(f"locked stop {tire}/{name}: distance after lock",
                            measured, _distance_with_drag(tr["vx"][k, i], mu_slide), 0.03, "rel", "m"))
    return checks


def slopes() -> list[Check]:
    """A 10 % grade: locked stops down- and uphill, a car held on a slope and one rolling off it.

    Locked from 100 km/h on dry asphalt (measured from lock, as ``locked_stops``): the stop follows
    m v dv/dx = -(m g (mu_slide cos γ + sin γ) + c v²) within 3 % (γ < 0 downhill; the loads are those
    of g cos γ). Held by 1500 N m per wheel on the 10 % grade with a 0.05 rad bank: no creep over 3 s
    (the stiction holds the pull). Released there: it rolls back at
    a = (m g sin γ - fr m g cos γ) / (m + Σ Iw/R²) (free-rolling wheels; 1-3 s) within 3 %: the
    rolling-resistance sign is smoothed over 1 rad/s of wheel speed, 0.4 % of a.
    """
    dry = SURFACES["dry_asphalt"]
    rise = np.arctan([-0.1, 0.1])
    car = Vehicle(P, num_vehicles=2)
    car.reset(speed=V100, road=[FrictionMap("dry_asphalt", grade=g) for g in rise])
    tr = simulate(car, 30.0, brake=P.brake_max, until_stopped=0.1, signals=("vx", "slip", "distance"))
    mu_slide = car.tire.slide_mu(P.static_wheel_loads[0], dry, 0)
    checks = []
    for i, grade in enumerate(rise):
        k = _lock_index(tr["slip"][:, i])
        expected = _distance_with_drag(tr["vx"][k, i], mu_slide, grade)
        checks.append(Check(f"locked stop on a {np.tan(grade):+.0%} grade: distance after lock",
                            stopping_distance(tr["distance"][:, i], tr["vx"][:, i], onset=k), expected, 0.03, "rel", "m"))
    grade = float(rise[1])
    held = Vehicle(P, num_vehicles=2)
    held.reset(speed=0.0, road=[FrictionMap("dry_asphalt", grade=grade, bank=0.05), FrictionMap("dry_asphalt", grade=grade)])
    th = simulate(held, 3.0, brake=np.array([[1500.0] * 4, [0.0] * 4]), signals=("t", "x", "y", "vx"))
    late = th["t"][:, 1] >= 1.0
    measured = -np.polyfit(th["t"][late, 1], th["vx"][late, 1], 1)[0]
    rolling = (P.mass * GRAVITY * (np.sin(grade) - P.rolling_resistance * np.cos(grade))) / (P.mass + P.rotating_mass)
    checks += [
        Check("held on a 10 % grade, 0.05 rad bank: creep over 3 s", np.hypot(np.ptp(th["x"][:, 0]), np.ptp(th["y"][:, 0])),
              1e-3, 0, "max", "m"),
        Check("released on a 10 % grade: rolling-back deceleration", measured, rolling, 0.03, "rel", "m/s²"),
    ]
    return checks


def combined_force() -> list[Check]:
    """Every tyre model's force stays within the friction circle, |F| <= mu Fz, over braking slip
    0-1 and slip angles 0-60° on every surface at the static front load. Each model is bounded by
    construction (STI: saturation f <= 1 and mu_s <= mu; PAC2002: the friction ellipse of its two
    peaks; Burckhardt and Dugoff: their curve's peak), so the limit is 1 up to round-off."""
    kappa, tan_alpha = (a.ravel() for a in np.meshgrid(-np.linspace(0.0, 1.0, 101), np.tan(np.radians(np.linspace(0.0, 60.0, 121)))))
    fz = P.static_wheel_loads[0]
    checks = []
    for name in TIRE_MODELS:
        tire = get_tire(name)
        worst = 0.0
        for row, surface in enumerate(SURFACE_NAMES):
            mu = SURFACES[surface]
            fx, fy = tire.forces(kappa, tan_alpha, fz, mu, row)
            worst = max(worst, float(np.hypot(fx, fy).max() / (mu * fz)))
        checks.append(Check(f"{name}: largest combined |F| / (mu Fz)", worst, 1.0 + 1e-12, 0, "max"))
    return checks


def peak_slip_oracle() -> list[Check]:
    """Truth-fed slip control at each wheel's peak slip never beats the peak-friction bound.

    Bound: every wheel at the highest peak mu over the loads seen in braking, plus drag.
    Upper check (1.25x) shows the oracle is good enough for the bound to be meaningful.
    """
    names = ["dry_asphalt", "wet_asphalt", "snow"]
    car = Vehicle(P, num_vehicles=len(names))
    car.reset(speed=V100, road=names)
    fz = P.static_wheel_loads
    surf = np.array([list(SURFACES).index(s) for s in names])
    mu = np.array([SURFACES[s] for s in names])
    target = -car.tire.peak(fz[None, :], mu[:, None], surf[:, None])[0]

    def brake(t, truth):  # balance the tire torque, plus slip feedback
        return np.clip(P.wheel_radius * truth["Fx"] + 4000.0 * (target - truth["slip"]), 0.0, P.brake_max)

    tr = simulate(car, 60.0, brake=brake, control_dt=0.001, until_stopped=0.1, signals=("vx", "distance"))
    checks = []
    loads = np.linspace(0.3, 1.6, 27) * fz[0]
    for i, name in enumerate(names):
        measured = stopping_distance(tr["distance"][:, i], tr["vx"][:, i])
        bound = _distance_with_drag(V100, car.tire.peak(loads, mu[i], surf[i])[1].max())
        checks.append(Check(f"peak-slip oracle {name}: distance ≥ peak-mu bound", measured, bound, 0, "min", "m"))
        checks.append(Check(f"peak-slip oracle {name}: distance ≤ 1.25 × bound", measured, 1.25 * bound, 0, "max", "m"))
    return checks


def coast_down() -> list[Check]:
    """(m + Σ Iw/Rw²) v̇ = -(fr m g + ½ ρ Cd A v²) within 2 %: the wheels' spin energy coasts down too.

    (Without the rotating mass, 149.5 kg for the paper's Iw = 4.07 kg m², the law is 11 % off.)
    Residual: free-rolling slip ~1e-3 and the first 0.5 s of pitch settling, skipped.
    """
    car = Vehicle(P)
    car.reset(speed=30.0)
    tr = simulate(car, 10.0, signals=("vx", "ax"))
    v = tr["vx"][50:, 0]
    predicted = -(P.rolling_resistance * P.mass * GRAVITY + AERO * v**2) / (P.mass + P.rotating_mass)
    return [Check("coast-down: worst relative deceleration error", np.abs(tr["ax"][50:, 0] / predicted - 1).max(), 0.02, 0, "max")]


def energy_budget() -> list[Check]:
    """Braking in a turn: kinetic + potential + dissipated - drive work is conserved within 1 % of the kinetic energy.

    The horizontal-to-pitch/roll coupling and the roll-centre jacking forces are not work-
    conjugate in the small-angle model; their work is of order F h Δθ ≈ 10 kN · 0.5 m · 0.05 rad.
    """
    car = Vehicle(P)
    car.reset(speed=20.0)
    e0 = mechanical_energy(car.state, P)
    simulate(car, 8.0, brake=lambda t, tr: np.full((1, 4), 600.0 if t >= 1.5 else 0.0),
             steer=lambda t, tr: np.array([min(t / 0.5, 1.0) * 0.03]), until_stopped=0.1)
    e1 = mechanical_energy(car.state, P)
    budget = (e1["kinetic"] + e1["potential"] + e1["dissipated"] - e1["drive_work"])[0]
    start = (e0["kinetic"] + e0["potential"])[0]
    return [Check("energy budget: residual / initial kinetic energy", abs(budget - start) / e0["kinetic"][0], 0.01, 0, "max")]


def step_convergence() -> list[Check]:
    """Halving physics_dt moves the 80 km/h, 700 N m stop by < 1 cm; RK4 at 1 ms matches Radau (rtol 1e-9)."""
    from scipy.integrate import solve_ivp

    distances = []
    for dt in (1e-3, 5e-4):
        car = Vehicle(P, physics_dt=dt)
        car.reset(speed=80 / 3.6)
        tr = simulate(car, 20.0, brake=np.full(4, 700.0), until_stopped=0.1, signals=("vx", "distance"))
        distances.append(stopping_distance(tr["distance"][:, 0], tr["vx"][:, 0]))
    car = Vehicle(P)
    car.reset(speed=20.0)
    s0 = car.state[0]
    car.step(np.full(4, 600.0), 0.03, substeps=1500)  # 1.5 s braking and steering, RK4
    rk4 = car.state[0]
    ref = solve_ivp(lambda t, y: car.derivative(y[None, :])[0], (0.0, 1.5), s0, method="Radau", rtol=1e-9, atol=1e-9)
    idx = [L.X, L.Y, L.U, L.V, L.R, L.OMEGA, L.OMEGA + 2, L.PITCH, L.ROLL]
    err = np.abs(rk4[idx] - ref.y[idx, -1]) / np.maximum(np.abs(ref.y[idx, -1]), 1e-3)
    return [
        Check("step convergence: |Δ stopping distance| for dt/2", abs(distances[0] - distances[1]), 0.01, 0, "max", "m"),
        Check("RK4 vs Radau after 1.5 s: worst relative state error", err.max() if ref.success else np.nan, 1e-5, 0, "max"),
    ]


def standstill() -> list[Check]:
    """Brake to a stop and hold 3 s (every 1 ms sample), and a car at rest with no input."""
    car = Vehicle(P)
    car.reset(speed=15.0)
    tr = simulate(car, 8.0, brake=np.full(4, 800.0), control_dt=0.001,
                  signals=("t", "vx", "x", "omega", "brake_torque_applied"))
    vx = tr["vx"][:, 0]
    k = int(np.flatnonzero(vx == 0.0)[0]) if (vx == 0.0).any() else len(vx) - 1
    hold = slice(k, None)
    rest = Vehicle(P)
    rest.reset(speed=0.0)
    before = rest.state
    simulate(rest, 3.0)
    moved = np.abs(rest.state[0, [L.X, L.Y, L.U, L.V, L.R]] - before[0, [L.X, L.Y, L.U, L.V, L.R]]).max()
    return [
        Check("standstill: all samples finite (1 = yes)", float(np.isfinite(vx).all()), 1.0, 0, "min"),
        Check("standstill: min vx", vx.min(), -1e-6, 0, "min", "m/s"),
        Check("standstill: hold time after the stop", tr["t"][-1, 0] - tr["t"][k, 0], 3.0, 0, "min", "s"),
        Check("standstill: creep (position change while held)", np.ptp(tr["x"][hold, 0]), 1e-3, 0, "max", "m"),
        Check("standstill: brake-torque change while held", np.abs(np.diff(tr["brake_torque_applied"][hold, 0], axis=0)).max(), 1e-6, 0, "max", "N m"),
        Check("at rest, no input, 3 s: movement", moved, 0.0, 0, "max"),
    ]


def split_mu() -> list[Check]:
    """Left wheels on dry asphalt, right on snow: the left side retards more and the car yaws left."""
    car = Vehicle(P)
    car.reset(speed=V100, road=FrictionMap.split("dry_asphalt", "snow"))
    tr = simulate(car, 0.5, brake=np.array([1200.0, 1200.0, 600.0, 600.0]), signals=("r", "Fx"))
    return [
        Check("split-mu: min yaw rate after 0.1 s (left > 0)", tr["r"][10:, 0].min(), 0.0, 0, "min", "rad/s"),
        Check("split-mu: min Fx_fl - Fx_fr after 0.1 s", (tr["Fx"][10:, 0, 0] - tr["Fx"][10:, 0, 1]).min(), 0.0, 0, "min", "N"),
    ]


def lift_off() -> list[Check]:
    """A wheel thrown above the ground carries Fz = 0 and no tire force until it lands."""
    car = Vehicle(P)
    car.reset(speed=20.0)
    s = car.state
    s[0, L.ZU] = P.tire_unloaded_radius + 0.02
    s[0, L.ZUD] = 0.2
    car.set_state(s)
    airborne, worst = 0, 0.0
    for _ in range(200):
        car.step(np.full(4, 300.0), 0.0, substeps=1)
        if car.state[0, L.ZU] > P.tire_unloaded_radius:
            airborne += 1
            tr = car.truth
            worst = max(worst, abs(tr["Fz"][0, 0]), abs(tr["Fx"][0, 0]), abs(tr["Fy"][0, 0]))
    return [
        Check("lift-off: samples in the air", airborne, 5, 0, "min"),
        Check("lift-off: largest |Fz|, |Fx|, |Fy| while airborne", worst, 0.0, 0, "max", "N"),
        Check("lift-off: Fz after landing", car.truth["Fz"][0, 0], 0.0, 0, "min", "N"),
    ]


def _run_1ms(car: Vehicle, seconds: float, brake: Callable[[dict], np.ndarray], steer: np.ndarray | None = None,
             ) -> dict[str, np.ndarray]:
    """Step every 1 ms (inputs from brake(truth) -> (N, 4) N m) and record truth and the tyre work.

    Returns (steps + 1, N, ...) arrays of vx, x, psi, omega, Fx, Fy, Fz, slip, slip_angle, and
    "tyre_work": the work done on the tyres at the rims (state E_TIRE_SLIP, J): dissipation plus
    the elastic energy the carcasses hold.
    """
    keys = ("vx", "x", "psi", "omega", "Fx", "Fy", "Fz", "slip", "slip_angle")
    rows: dict[str, list] = {k: [] for k in (*keys, "tyre_work")}
    truth = car.truth
    for step in range(int(round(seconds / 1e-3)) + 1):
        for k in keys:
            rows[k].append(truth[k])
        rows["tyre_work"].append(car.state[:, L.E_TIRE_SLIP])
        if step * 1e-3 < seconds - 1e-9:
            car.step(brake(truth), steer, substeps=round(1e-3 / car.physics_dt))
            truth = car.truth
    return {k: np.array(v) for k, v in rows.items()}


def _work_returned(tyre_work: np.ndarray) -> np.ndarray:
    """Largest work the tyres did on the car over any interval (J, per vehicle): the largest drop of
    the rim work over time. A passive tyre returns at most the elastic energy its carcass held."""
    later_min = np.minimum.accumulate(tyre_work[::-1], axis=0)[::-1]
    return (tyre_work - later_min).max(axis=0)


class _LockThenRelease:
    """Brake commands, one call per 1 ms sample: full brakes until every wheel of a vehicle is locked
    (slip > 0.99) and its speed is down to `release_speed`, then zero (the actuator's lag and rate
    limit release the brake). `release_step`: the sample at which each vehicle's release began."""

    def __init__(self, release_speed: np.ndarray) -> None:
        self.release_speed = release_speed
        self.release_step = np.full(len(release_speed), -1)
        self.calls = 0

    def __call__(self, truth: dict) -> np.ndarray:
        locked = (truth["slip"] > 0.99).all(axis=1)
        now = (self.release_step < 0) & locked & (truth["vx"] <= self.release_speed)
        self.release_step[now] = self.calls
        self.calls += 1
        return np.where((self.release_step >= 0)[:, None], 0.0, P.brake_max[None, :])


def release_from_lock() -> list[Check]:
    """A wheel released from lock at 10, 2 and 1 m/s returns to free rolling without driving the car.

    Locked, each tyre's carcass holds a deflection F/k (k = C/sigma, ~14 mm on dry asphalt) and
    the elastic energy E = F^2/(2k). Released, that energy can spin the wheel past the car by at
    most Delta = sqrt(2 E / m_r), m_r = (Iw/Rw^2) (m/4) / (Iw/Rw^2 + m/4) (each wheel against its
    quarter of the car), with the largest E of any wheel over the 2 s after release. The tyres' work
    on the car stays below their carcass energy plus 1 J. One second after release every wheel rolls
    within 0.3 % of the car's speed (free rolling: the rolling-resistance slip fr/(C/Fz) = 0.07 %,
    and the carcass mode, time constant sigma/v <= 0.25 s, has decayed by e^-4). At 1 m/s the car
    must not roll back (vx >= -0.01 m/s).
    """
    speeds = np.array([10.0, 2.0, 1.0])
    window = 2001  # samples: 2 s after the release
    car = Vehicle(P, num_vehicles=len(speeds))
    car.reset(speed=speeds + 8.0)
    brake = _LockThenRelease(speeds)
    tr = _run_1ms(car, 3.5, brake)
    m_wheel = P.wheel_inertia / P.wheel_radius**2
    m_r = m_wheel * (P.mass / 4) / (m_wheel + P.mass / 4)
    checks = []
    for i, v in enumerate(speeds):
        k = brake.release_step[i]
        measured, bound = np.full(4, np.nan), np.full(2, np.nan)
        if 0 <= k <= len(tr["vx"]) - window:
            after = {key: a[k : k + window, i] for key, a in tr.items()}
            c_kappa, c_alpha = car.tire.stiffness(np.maximum(after["Fz"], 1e-9), SURFACES["dry_asphalt"], 0)
            e_x = after["Fx"] ** 2 * P.relaxation_length_long / (2 * c_kappa)  # (samples, 4) J
            e_y = after["Fy"] ** 2 * P.relaxation_length_lat / (2 * c_alpha)
            vx = after["vx"][:, None]
            rim = P.wheel_radius * after["omega"]
            measured = np.array([(rim - vx).max(), np.abs(rim / vx - 1.0)[1000:].max(),
                                 _work_returned(after["tyre_work"][:, None])[0], vx.min()])
            bound = np.array([np.sqrt(2 * e_x.max() / m_r), (e_x + e_y).max(axis=0).sum() + 1.0])
        name = f"release from lock at {v:g} m/s"
        checks += [
            Check(f"{name}: largest R ω - vx (carcass energy bound)", measured[0], bound[0], 0, "max", "m/s"),
            Check(f"{name}: largest |R ω / vx - 1| after 1 s", measured[1], 3e-3, 0, "max"),
            Check(f"{name}: tyre work on the car (carcass energy + 1 J)", measured[2], bound[1], 0, "max", "J"),
            Check(f"{name}: min vx", measured[3], -0.01, 0, "min", "m/s"),
        ]
    return checks


def low_speed_stops() -> list[Check]:
    """Stops to rest at standstill speeds 0.001 and 0.05 m/s: no roll-back, no tyre work, the same rest position.

    Full brakes from 10 m/s (locked wheels) and 800 N m from 15 m/s (rolling wheels to the end).
    Static friction holds the car once its velocity passes through zero, so the threshold only cuts
    the last v_s^2/(2 a) of travel: the rest positions agree within v_s^2/(2 a) + v_s dt
    (v_s = 0.05 m/s, a the deceleration before it, dt = 1 ms, the substep that detects the stop).
    From free rolling the tyres hold no energy that they could return: their work on the car over
    any interval stays below 1 J.
    """
    thresholds = (0.001, 0.05)
    runs = ((10.0, P.brake_max), (15.0, np.full(4, 800.0)))
    params = [P.replace(standstill_speed=s) for _ in runs for s in thresholds]
    car = Vehicle(P, num_vehicles=len(params))
    car.reset(speed=[v for v, _ in runs for _ in thresholds], params=params)
    brake = np.repeat(np.array([b for _, b in runs]), len(thresholds), axis=0)
    tr = _run_1ms(car, 4.0, lambda truth: brake)
    returned = _work_returned(tr["tyre_work"])
    checks = []
    for j, (v0, b) in enumerate(runs):
        lo, hi = 2 * j, 2 * j + 1
        name = f"stop from {v0:g} m/s, {'full brakes' if b[0] == P.brake_max[0] else f'{b[0]:g} N m'}"
        k = int(np.flatnonzero(tr["vx"][:, hi] < thresholds[1])[0])
        decel = (tr["vx"][k - 200, hi] - tr["vx"][k, hi]) / 0.2
        tol = thresholds[1] ** 2 / (2 * decel) + thresholds[1] * 1e-3
        checks += [
            Check(f"{name}: min vx, standstill speed 0.001", tr["vx"][:, lo].min(), -0.01, 0, "min", "m/s"),
            Check(f"{name}: tyre work on the car, standstill speed 0.001", returned[lo], 1.0, 0, "max", "J"),
            Check(f"{name}: tyre work on the car, standstill speed 0.05", returned[hi], 1.0, 0, "max", "J"),
            Check(f"{name}: rest position, standstill speed 0.001 vs 0.05", tr["x"][-1, lo], tr["x"][-1, hi], tol,
                  "abs", "m"),
        ]
    return checks


def locked_steer() -> list[Check]:
    """A car sliding on locked wheels does not answer ±0.1 rad of steer: a sliding tyre's force opposes
    its sliding velocity whatever the wheel's heading, on every tyre model.

    20 m/s on dry asphalt, brakes at their maximum with the wheels straight until all four lock,
    then ±0.1 rad. With isotropic sliding friction the steer produces no yaw moment; the 0.05 rad
    band (half the steer) leaves room for the lateral carcass transient while the steering actuator
    turns the wheels (time constant 50 ms), against the 0.47 rad of a force that follows the wheel
    plane. The front tyres' lateral force must oppose their lateral sliding (Fy sign(α) >= 0).
    """
    checks = []
    for tire in TIRE_MODELS:
        car = Vehicle(P, tire=tire, num_vehicles=2)
        car.reset(speed=20.0)
        while not (car.truth["slip"] > 0.99).all():
            car.step(P.brake_max, 0.0, substeps=1)
        psi0 = car.truth["psi"].copy()
        tr = _run_1ms(car, 4.0, lambda truth: P.brake_max, steer=np.array([0.1, -0.1]))
        for i, steer in enumerate((0.1, -0.1)):
            k = int(np.flatnonzero(tr["vx"][:, i] < 0.1)[0])
            alpha = tr["slip_angle"][:k, i, :2]
            lateral = (tr["Fy"][:k, i, :2] * np.sign(alpha))[np.abs(alpha) > 0.01]
            name = f"locked {tire}, steer {steer:+g} rad"
            checks += [
                Check(f"{name}: |yaw change| over the slide", np.abs(tr["psi"][:k, i] - psi0[i]).max(), 0.05, 0, "max",
                      "rad"),
                Check(f"{name}: min front Fy sign(α)", lateral.min(), 0.0, 0, "min", "N"),
            ]
    return checks


def _locked_all() -> list[Check]:
    return [c for tire in TIRE_MODELS for c in locked_wheel_stops(tire)]


CHECKS: dict[str, Callable[[], list[Check]]] = {
    "static": static_equilibrium,
    "rolling_start": rolling_start,
    "symmetry": symmetry,
    "load_transfer": braking_load_transfer,
    "cornering": steady_cornering,
    "body_angles": body_angles,
    "locked_stops": _locked_all,
    "oracle": peak_slip_oracle,
    "coast_down": coast_down,
    "energy": energy_budget,
    "convergence": step_convergence,
    "standstill": standstill,
    "split_mu": split_mu,
    "slopes": slopes,
    "combined_force": combined_force,
    "lift_off": lift_off,
    "release": release_from_lock,
    "low_speed_stops": low_speed_stops,
    "locked_steer": locked_steer,
}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="abs-env validate", description="Plant validation against analytic physics.")
    parser.add_argument("checks", nargs="*", help=f"subset to run (default: all): {', '.join(CHECKS)}")
    args = parser.parse_args(argv)
    unknown = sorted(set(args.checks) - set(CHECKS))
    if unknown:
        parser.error(f"unknown checks {unknown}; valid: {', '.join(CHECKS)}")
    names = args.checks or list(CHECKS)
    rows = []
    for name in tqdm(names, desc="validate", unit="check"):
        rows += CHECKS[name]()
    print("| check | measured | criterion | result |\n|---|---:|---|---|")
    print("\n".join(c.row() for c in rows))
    failed = [c.name for c in rows if not c.passed]
    print(f"\n{len(rows) - len(failed)} passed, {len(failed)} failed")
    if failed:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
