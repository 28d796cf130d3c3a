"""Right-hand side of the 16-DOF truth plant (compiled).

Degrees of freedom: sprung mass 6 (x, y, heave z, roll, pitch, yaw), unsprung vertical 4,
wheel spin 4, front-wheel steer 2 (first-order actuators). Further states: tire carcass
deflections (as transient slips: deflection over relaxation length) and brake torque
capacities. Energy sinks are integrated alongside so that the energy budget can be closed.

Modelling choices (README, "Plant"):
- horizontal motion (x, y, yaw) of the whole vehicle mass in the heading frame; roll,
  pitch and heave of the sprung mass about its own CG, small angles;
- longitudinal tire forces reach the body at ground level (no anti-dive geometry),
  lateral forces at the roll-centre height; the part of the lateral load transfer below
  the roll centre goes straight to the tires (geometric load transfer);
- suspension springs, dampers and anti-roll bars between body corners and unsprung
  masses; radial tire spring-damper with lift-off (Fz = 0);
- tire forces through a spring-damper carcass in series with the contact patch, whose force
  is the chosen steady-state model's secant stiffness at the rim slip times the patch slip
  (``_carcass``): the deflection is bounded by friction, the tire is passive, and the carcass
  damping (the low-speed damping, fading out above a threshold speed, but at least
  CARCASS_DAMPING_TIME times the stiffness) bounds the transient's rate;
- gravity moments of the leaning sprung mass in roll (about the roll centres) and pitch (about
  the ground);
- rolling-resistance torque, aerodynamic drag at the CG, stiction-correct brakes.
"""

import math

import numpy as np
from numba import njit

from abs_env.brakes import actuator_rate, applied_torque
from abs_env.steering import steer_rate
from abs_env.tires.kernels import tire_force, tire_stiffness
from abs_env.vehicle import layout as L

CREEP_SPEED = 0.01
"""m/s: the rim slips are taken relative to max(|v_wx|, CREEP_SPEED), so that at standstill a
slipping contact slides (Coulomb friction regularised over this speed) and rest is finite."""
CARCASS_DAMPING_TIME = 2.0e-3
"""s: the tire carcass damping is at least this time its stiffness (d >= k T). It bounds the rate
of the transient slips by 1/T (stable explicit RK4 for every physics_dt up to 5 ms) where the
sliding tire's secant relaxation length is tiny (low friction, high slip speed)."""


@njit(cache=True, inline="always", error_model="numpy", fastmath={"contract", "arcp", "nsz"})
def _secant(force: float, stiffness: float, slip: float) -> float:
    """Secant ratio F/(C slip) of the steady-state curve (>= 0, 1 in the linear range; 1 at zero slip)."""
    if force != 0.0:
        return force / (stiffness * slip)
    return 1.0 if slip == 0.0 and stiffness > 0.0 else 0.0


@njit(cache=True, inline="always", error_model="numpy", fastmath={"contract", "arcp", "nsz"})
def _carcass(kp: float, ap: float, slip_x: float, slip_y: float, v_ref: float, damping: float, fz: float,
             mu: float, surface: int, sig_x: float, sig_y: float, model: int,
             tp: np.ndarray) -> tuple[float, float, float, float]:
    """Tire force (Fx, Fy) in N (ISO wheel axes) and the rates (1/s) of the transient slips kp, ap.

    kp = u/sig_x, ap = v/sig_y: the carcass deflections (m) over the relaxation lengths sig_x,
    sig_y (m). slip_x = R omega - v_wx, slip_y = -v_wy: the rim's slip velocities (m/s); v_ref =
    max(|v_wx|, CREEP_SPEED) (m/s); damping: the low-speed damping at this speed (s/m).
    A Kelvin-Voigt carcass (stiffness k = C/sig, damping d = C c) in series with the contact
    patch, whose force is the steady-state model's secant stiffness g C at the rim slip times the
    patch slip: F = k u + d du/dt = g C (slip - du/dt)/v_ref. So in steady state F is the
    steady-state force at the rim slip, |u| <= |F|/k is bounded by friction, and the tire is
    passive (it dissipates F^2 v_ref/(g C) + d (du/dt)^2 and stores k u^2/2).
    """
    cx = max(damping, CARCASS_DAMPING_TIME / sig_x)  # s/m: d/C
    cy = max(damping, CARCASS_DAMPING_TIME / sig_y)
    kappa = slip_x / v_ref
    tan_alpha = slip_y / v_ref
    fxs, fys = tire_force(model, tp, kappa, tan_alpha, fz, mu, surface)
    ck, ca = tire_stiffness(model, tp, fz, mu, surface)
    gx = _secant(fxs, ck, kappa)
    gy = _secant(fys, ca, tan_alpha)
    qx = cx * v_ref + gx
    qy = cy * v_ref + gy
    return (ck * gx * (kp + cx * slip_x) / qx, ca * gy * (ap + cy * slip_y) / qy,
            (gx * slip_x - v_ref * kp) / (sig_x * qx), (gy * slip_y - v_ref * ap) / (sig_y * qy))


@njit(cache=True, error_model="numpy", fastmath={"contract", "arcp", "nsz"})
def rhs(s, ds, wk, brake_cmd, steer_cmd, drive, mu, surf, p, model, tp, grav):
    """Write d(state)/dt into ds and per-corner quantities into wk.

    s, ds: (NS,) state and its derivative; wk: (NK,) work row (layout K_*);
    brake_cmd, drive: (4,) N m; steer_cmd: (2,) rad (left, right front);
    mu: (4,) peak friction under each wheel; surf: (4,) surface shape indices;
    p: parameter array (VehicleParams.to_array); model, tp: tire model id and parameters;
    grav: (3,) gravity per unit g in the road plane, along world x, world y and into the road
    (``abs_env.road.slope_gravity``; (0, 0, 1) on a level road). The plant moves in that plane:
    the in-plane part accelerates the whole mass (an accelerometer does not feel it; ``ax``, ``ay``
    below are the specific forces), the normal part loads the suspension and tires.
    """
    g = p[L.P_G] * grav[2]
    u = s[L.U]
    v = s[L.V]
    r = s[L.R]
    rw = p[L.P_RW]
    iw = p[L.P_IW]

    # --- suspension: corner lengths, rates and forces (positive pushes the body up) ---
    for i in range(4):
        xr = p[L.P_CX + i] - p[L.P_XS]
        yi = p[L.P_CY + i]
        wk[L.K_LEN + i] = s[L.Z] - xr * s[L.PITCH] + yi * s[L.ROLL] - s[L.ZU + i]
        wk[L.K_LDOT + i] = s[L.W] - xr * s[L.Q] + yi * s[L.P] - s[L.ZUD + i]
    damper_power = 0.0
    for i in range(4):
        ldot = wk[L.K_LDOT + i]
        wk[L.K_FSUS + i] = p[L.P_KS + i] * (p[L.P_L0 + i] - wk[L.K_LEN + i]) - p[L.P_CS + i] * ldot
        damper_power += p[L.P_CS + i] * ldot * ldot
    for axle in range(2):
        i = 2 * axle
        width = 2.0 * p[L.P_CY + i]
        f_arb = p[L.P_KARB_F + axle] * (wk[L.K_LEN + i] - wk[L.K_LEN + i + 1]) / (width * width)
        wk[L.K_FSUS + i] -= f_arb
        wk[L.K_FSUS + i + 1] += f_arb

    # --- tires: vertical load, slips, forces; wheels and brakes ---
    sum_fx = 0.0
    sum_fy = 0.0
    yaw_moment = 0.0
    tire_vert_power = 0.0
    slip_power = 0.0
    roll_power = 0.0
    brake_power = 0.0
    drive_power = 0.0
    v_low = p[L.P_VLS]
    for i in range(4):
        xi = p[L.P_CX + i]
        yi = p[L.P_CY + i]
        zud = s[L.ZUD + i]
        deflection = p[L.P_R0] - s[L.ZU + i]
        fz_elastic = p[L.P_KT] * deflection if deflection > 0.0 else 0.0
        fz = fz_elastic - p[L.P_CT] * zud if deflection > 0.0 else 0.0
        if fz < 0.0:
            fz = 0.0
        tire_vert_power += (fz_elastic - fz) * zud

        cd, sd = (math.cos(s[L.DELTA + i]), math.sin(s[L.DELTA + i])) if i < 2 else (1.0, 0.0)
        vx = u - r * yi
        vy = v + r * xi
        vwx = vx * cd + vy * sd
        vwy = -vx * sd + vy * cd
        omega = s[L.OMEGA + i]
        slip_speed = rw * omega - vwx
        speed = abs(vwx)

        damping = 0.5 * (1.0 + math.cos(math.pi * speed / v_low)) * p[L.P_CLS] if speed < v_low else 0.0
        fx, fy, ds[L.KAPPA + i], ds[L.TALPHA + i] = _carcass(
            s[L.KAPPA + i], s[L.TALPHA + i], slip_speed, -vwy, max(speed, CREEP_SPEED), damping, fz, mu[i], surf[i],
            p[L.P_SIGX], p[L.P_SIGY], model, tp)
        fxb = fx * cd - fy * sd
        fyb = fx * sd + fy * cd
        sum_fx += fxb
        sum_fy += fyb
        yaw_moment += xi * fyb - yi * fxb

        spin = omega / p[L.P_WRR]  # tanh(spin) is +-1 to double precision beyond |spin| = 19.1
        rolling = -p[L.P_FR] * fz * rw * (math.tanh(spin) if abs(spin) < 20.0 else math.copysign(1.0, spin))
        net = drive[i] - rw * fx + rolling
        t_app = applied_torque(net, omega, s[L.TB + i], iw, p[L.P_TAUS])
        ds[L.OMEGA + i] = (net - t_app) / iw
        ds[L.TB + i] = actuator_rate(s[L.TB + i], brake_cmd[i], p[L.P_TBMAX + i], p[L.P_TAUB], p[L.P_RATEB])

        slip_power -= fx * (vwx - rw * omega) + fy * vwy
        roll_power -= rolling * omega
        brake_power += t_app * omega
        drive_power += drive[i] * omega

        wk[L.K_FX + i] = fx
        wk[L.K_FY + i] = fy
        wk[L.K_FZ + i] = fz
        wk[L.K_VWX + i] = vwx
        wk[L.K_VWY + i] = vwy
        wk[L.K_TAPP + i] = t_app
        wk[L.K_FXB + i] = fxb
        wk[L.K_FYB + i] = fyb

    # --- horizontal motion of the whole vehicle (heading frame) ---
    m = p[L.P_M]
    f_aero = p[L.P_AERO] * u * abs(u)
    ax = (sum_fx - f_aero) / m
    ay = sum_fy / m
    cpsi = math.cos(s[L.YAW])
    spsi = math.sin(s[L.YAW])
    g_x = p[L.P_G] * (grav[0] * cpsi + grav[1] * spsi)  # the slope's pull in the heading frame
    g_y = p[L.P_G] * (grav[1] * cpsi - grav[0] * spsi)
    ds[L.X] = u * cpsi - v * spsi
    ds[L.Y] = u * spsi + v * cpsi
    ds[L.YAW] = r
    ds[L.U] = v * r + ax + g_x
    ds[L.V] = -u * r + ay + g_y
    ds[L.R] = yaw_moment / p[L.P_IZ]

    # --- unsprung vertical, with geometric (roll-centre) load transfer on the tires ---
    hs = p[L.P_HS]
    roll_moment = 0.0
    for axle in range(2):
        i = 2 * axle
        hrc = p[L.P_HRC_F + axle]
        m_axle = p[L.P_MU + i] + p[L.P_MU + i + 1]
        fy_axle = wk[L.K_FYB + i] + wk[L.K_FYB + i + 1]
        transfer = (fy_axle * hrc + m_axle * ay * (rw - hrc)) / (2.0 * p[L.P_CY + i])
        for j in range(2):
            k = i + j
            jack = transfer if j == 1 else -transfer
            ds[L.ZU + k] = s[L.ZUD + k]
            ds[L.ZUD + k] = (wk[L.K_FZ + k] - wk[L.K_FSUS + k] - jack) / p[L.P_MU + k] - g
        roll_moment += (hs - hrc) * (fy_axle - m_axle * ay)

    # --- sprung mass: heave, roll, pitch about its CG ---
    # A suspension force acts at its roll centre (roll) and at ground level (pitch: no anti-dive
    # geometry); rolled by phi, the CG leans (hs - hrc) phi beyond it, pitched by theta hs theta:
    # the gravity moments ms g (hs - hrc) phi and ms g hs theta, carried by the actual forces.
    f_body = 0.0
    pitch_moment = 0.0
    for i in range(4):
        fs = wk[L.K_FSUS + i]
        f_body += fs
        roll_moment += (p[L.P_CY + i] + (hs - p[L.P_HRC_F + i // 2]) * s[L.ROLL]) * fs
        pitch_moment -= (p[L.P_CX + i] - p[L.P_XS] - hs * s[L.PITCH]) * fs
        mu_i = p[L.P_MU + i]
        pitch_moment -= hs * (wk[L.K_FXB + i] - mu_i * ax) + mu_i * ax * rw
    ds[L.Z] = s[L.W]
    ds[L.W] = f_body / p[L.P_MS] - g
    ds[L.ROLL] = s[L.P]
    ds[L.PITCH] = s[L.Q]
    ds[L.P] = roll_moment / p[L.P_IX]
    ds[L.Q] = pitch_moment / p[L.P_IY]

    # --- steering actuators ---
    ds[L.DELTA] = steer_rate(s[L.DELTA], steer_cmd[0], p[L.P_TAUD])
    ds[L.DELTA + 1] = steer_rate(s[L.DELTA + 1], steer_cmd[1], p[L.P_TAUD])

    # --- energy sinks and odometer ---
    ds[L.E_DAMPER] = damper_power
    ds[L.E_TIRE_VERT] = tire_vert_power
    ds[L.E_TIRE_SLIP] = slip_power
    ds[L.E_AERO] = f_aero * u
    ds[L.E_ROLL] = roll_power
    ds[L.E_BRAKE] = brake_power
    ds[L.E_DRIVE] = drive_power
    ds[L.ODO] = math.sqrt(u * u + v * v)

