"""Compiled per-step arithmetic of the environment core (driver inputs, observation, reward,
episode bookkeeping): one loop over the environments instead of dozens of small array
operations, so that a single environment and a batch of 1024 both step fast.

Accumulator columns (``acc``): see the ``A_*`` constants.
"""

import math

from numba import njit

from abs_env import observation as O

A_ONSET, A_STOP, A_IDEAL, A_SPEED0, A_HEADING0, A_RADIUS = 0, 1, 2, 3, 4, 5
A_SLIP_SQ, A_SLIP_N, A_LOCK, A_YAW, A_LATERAL, A_EST_N, A_NIS, A_NEES = 6, 7, 8, 9, 10, 11, 12, 13
A_EST_SQ = 14  # 14..20: vx, vy, r, slip, Fx, Fyf, Fyr squared errors
A_SIDESLIP, A_LANE = 21, 22  # largest body sideslip (rad); lane limit of the run (m, inf on a circle)
NA = 23

MODE_ESTIMATED, MODE_MEASURED, MODE_TRUE = 0, 1, 2
MIN_IDEAL = 1e-6  # m: the rewards divide by max(ideal distance, MIN_IDEAL), never by zero
_OBS_SCALE = O.SCALE_VECTOR
_S = O.SLICES
SLIP0, FX0, WS0, WA0, TQ0, DM0 = (_S[k].start for k in O.WHEEL_FIELDS)
VX, VY, YR, AXI, AYI, STI = (_S[k] for k in O.GLOBAL_FIELDS)


@njit(cache=True)
def driver_inputs(t, brake_prof, steer_prof, steer_hold, demand, steer):
    """Driver brake demand (N, 4) N m and steering (N,) rad at times t from the parametric profiles.

    brake_prof rows: level x4, ramp, start, release; steer_prof rows: initial, angle, start;
    steer_hold: trimmed steering of circle starts (NaN when none).
    """
    for n in range(t.shape[0]):
        bp = brake_prof[n]
        on = bp[5] <= t[n] < bp[6]
        frac = 1.0 if bp[4] <= 0.0 else min(max((t[n] - bp[5]) / bp[4], 0.0), 1.0)
        for i in range(4):
            demand[n, i] = bp[i] * frac if on else 0.0
        sp = steer_prof[n]
        steer[n] = sp[1] if t[n] >= sp[2] else sp[0]
        if not math.isnan(steer_hold[n]):
            steer[n] = steer_hold[n]


@njit(cache=True)
def brake_command(torque_mode, action, normalised, command, demand, brake_max, passthrough, dt, valve_rates):
    """Controller command -> min(command, driver demand) per wheel, N m (in `command`).

    torque_mode: action in [-1, 1] (clipped) maps linearly to [0, brake_max]; otherwise the
    action is a valve state per wheel (0 dump, 1 hold, 2 build) that moves the command at
    valve_rates (N m/s). `normalised` receives the action on [-1, 1] (torque) or command / brake_max.
    passthrough envs get the driver demand unmodulated.
    """
    for n in range(action.shape[0]):
        for i in range(4):
            if torque_mode:
                a = min(max(action[n, i], -1.0), 1.0)
                normalised[n, i] = a
                wanted = 0.5 * (a + 1.0) * brake_max[n, i]
            else:
                wanted = min(max(command[n, i] + valve_rates[int(action[n, i])] * dt, 0.0), brake_max[n, i])
                normalised[n, i] = wanted / brake_max[n, i]
            command[n, i] = demand[n, i] if passthrough[n] else min(wanted, demand[n, i])


@njit(cache=True)
def observe(mode, first, rows, obs, wheel_prev, ws, dt, rw, iw,
            t_slip, t_fx, t_omega, t_tb, t_vx, t_vy, t_r, t_ax, t_ay, t_steer,
            meas, e_slip, e_fx, e_omega, e_vx, e_vy, e_r, demand):
    """Normalised observation rows for envs `rows` (SPEC §6 layout, see ``observation.py``); ws: (4,) scratch."""
    for n in rows:
        o = obs[n]
        if mode == MODE_TRUE:
            for i in range(4):
                ws[i] = t_omega[n, i] * rw
                o[SLIP0 + i] = t_slip[n, i]
                o[FX0 + i] = t_fx[n, i]
                o[TQ0 + i] = t_tb[n, i]
            o[VX], o[VY], o[YR], o[AXI], o[AYI] = t_vx[n], t_vy[n], t_r[n], t_ax[n], t_ay[n]
            o[STI] = 0.5 * (t_steer[n, 0] + t_steer[n, 1])
        else:
            m = meas[n]
            for i in range(4):
                o[TQ0 + i] = m[8 + i]
            o[AXI], o[AYI], o[STI] = m[0], m[1], m[7]
            if mode == MODE_ESTIMATED:
                for i in range(4):
                    ws[i] = e_omega[n, i] * rw
                    o[SLIP0 + i] = e_slip[n, i]
                    o[FX0 + i] = e_fx[n, i]
                o[VX], o[VY], o[YR] = e_vx[n], e_vy[n], e_r[n]
            else:  # raw sensors: reference speed = fastest wheel; force from each wheel's torque balance
                v_ref = 0.0
                for i in range(4):
                    ws[i] = m[3 + i] * rw
                    v_ref = max(v_ref, ws[i])
                for i in range(4):
                    o[SLIP0 + i] = (v_ref - ws[i]) / max(v_ref, ws[i], 0.1)
                    accel = 0.0 if first else (ws[i] - wheel_prev[n, i]) / dt
                    o[FX0 + i] = (m[8 + i] + iw * accel / rw) / rw
                o[VX], o[VY], o[YR] = v_ref, 0.0, m[2]
        for i in range(4):
            o[WS0 + i] = ws[i]
            o[WA0 + i] = 0.0 if first else (ws[i] - wheel_prev[n, i]) / dt
            o[DM0 + i] = demand[n, i]
            wheel_prev[n, i] = ws[i]
        for k in range(o.shape[0]):
            o[k] = min(max(o[k] / _OBS_SCALE[k], -O.OBS_LIMIT), O.OBS_LIMIT)


@njit(cache=True)
def reward_and_bookkeeping(acc, reward, terminated, truncated, steps, max_steps, prev_dist, prev_speed, action, prev_action,
                           demand, steer, w_dist, w_lock, w_yaw, w_jerk, dt, wheelbase, understeer, g,
                           lock_slip, lock_speed, stop_speed, sideslip_speed, has_cov, peak_slip, rule,
                           t_vx, t_vy, t_r, t_slip, t_fx, t_fy, t_dist, t_x, t_y, t_psi,
                           e_vx, e_vy, e_r, e_slip, e_fx, e_fyf, e_fyr, e_nis, s_vx, s_vy, s_r, s_fx):
    """Reward from truth, episode accumulators, termination (stop) and truncation (duration)."""
    for n in range(t_vx.shape[0]):
        a = acc[n]
        vx = t_vx[n]
        braking = not math.isnan(a[A_ONSET])
        for i in range(4):
            braking = braking or demand[n, i] > 0.0
        if math.isnan(a[A_ONSET]) and braking:
            a[A_ONSET] = prev_dist[n]
        moved = t_dist[n] - prev_dist[n] if braking else 0.0
        fast = vx > lock_speed
        locked = 0
        for i in range(4):
            if fast and t_slip[n, i] > lock_slip:
                locked += 1
        intended = vx * steer[n] / (wheelbase + understeer * vx * vx / g)
        yaw_err = abs(t_r[n] - intended)
        jerk = 0.0
        for i in range(4):
            jerk += (action[n, i] - prev_action[n, i]) ** 2
            prev_action[n, i] = action[n, i]
        reward[n] = -w_dist * moved / max(a[A_IDEAL], MIN_IDEAL) - w_lock * locked * dt - w_yaw * yaw_err * dt - w_jerk * jerk

        steps[n] += 1
        speed = math.hypot(vx, t_vy[n])  # ground speed: a car spinning across the road has not stopped
        stopped = speed < stop_speed
        if stopped and math.isnan(a[A_STOP]):
            frac = min(max((prev_speed[n] - stop_speed) / max(prev_speed[n] - speed, 1e-12), 0.0), 1.0)
            onset = 0.0 if math.isnan(a[A_ONSET]) else a[A_ONSET]
            a[A_STOP] = prev_dist[n] + frac * (t_dist[n] - prev_dist[n]) - onset
        if fast and braking:
            for i in range(4):
                a[A_SLIP_SQ] += (t_slip[n, i] - peak_slip[n, rule[n, i]]) ** 2
            a[A_SLIP_N] += 4.0
        if locked > 0:
            a[A_LOCK] += dt
        a[A_YAW] = max(a[A_YAW], yaw_err)
        if speed > sideslip_speed:  # atan2: a car sliding backwards has a sideslip beyond pi/2
            a[A_SIDESLIP] = max(a[A_SIDESLIP], math.atan2(abs(t_vy[n]), vx))
        a[A_LATERAL] = max(a[A_LATERAL], _path_offset(t_x[n], t_y[n], a[A_HEADING0], a[A_RADIUS]))
        ds = 0.0
        dfx = 0.0
        for i in range(4):
            ds += (e_slip[n, i] - t_slip[n, i]) ** 2
            dfx += (e_fx[n, i] - t_fx[n, i]) ** 2
        a[A_EST_SQ] += (e_vx[n] - vx) ** 2
        a[A_EST_SQ + 1] += (e_vy[n] - t_vy[n]) ** 2
        a[A_EST_SQ + 2] += (e_r[n] - t_r[n]) ** 2
        a[A_EST_SQ + 3] += ds / 4.0
        a[A_EST_SQ + 4] += dfx / 4.0
        a[A_EST_SQ + 5] += (e_fyf[n] - t_fy[n, 0] - t_fy[n, 1]) ** 2
        a[A_EST_SQ + 6] += (e_fyr[n] - t_fy[n, 2] - t_fy[n, 3]) ** 2
        a[A_EST_N] += 1.0
        if has_cov:
            a[A_NIS] += e_nis[n]
            nees = ((e_vx[n] - vx) / s_vx[n]) ** 2 + ((e_vy[n] - t_vy[n]) / s_vy[n]) ** 2 + ((e_r[n] - t_r[n]) / s_r[n]) ** 2
            for i in range(4):
                nees += ((e_fx[n, i] - t_fx[n, i]) / s_fx[n, i]) ** 2
            a[A_NEES] += nees
        prev_dist[n] = t_dist[n]
        prev_speed[n] = speed
        terminated[n] = stopped
        truncated[n] = (not stopped) and steps[n] >= max_steps[n]


@njit(cache=True, inline="always")
def _path_offset(x, y, heading, radius):
    """Distance from the reference path: the initial heading line, or the initial circle."""
    if math.isinf(radius):
        return abs(-math.sin(heading) * x + math.cos(heading) * y)
    cx = -radius * math.sin(heading)
    cy = radius * math.cos(heading)
    return abs(math.hypot(x - cx, y - cy) - abs(radius))


# ---------------------------------------------------------------------- ABS-v1 (abs_env.interface)
ACT0 = O.OBS_SIZE  # v1 observation: the last action (4), then Fx / Fz (4), after the v0 layout
MU0 = O.OBS_SIZE + 4


@njit(cache=True)
def brake_fraction(action, normalised, command, demand, passthrough, log_range):
    """v1 action in [-1, 1] (clipped) -> command = demand * f(a), N m (in `command`).

    f = (K**u - 1) / (K - 1) with u = (a + 1) / 2 and K = log_range > 1; f = u for log_range <= 1.
    a = +1 passes the demand exactly, a = -1 releases the brake. `normalised` receives the clipped action.
    """
    for n in range(action.shape[0]):
        for i in range(4):
            a = min(max(action[n, i], -1.0), 1.0)
            normalised[n, i] = a
            if a >= 1.0 or passthrough[n]:
                command[n, i] = demand[n, i]
                continue
            u = 0.5 * (a + 1.0)
            f = u if log_range <= 1.0 else (log_range**u - 1.0) / (log_range - 1.0)
            command[n, i] = demand[n, i] * f


@njit(cache=True)
def observe_v1(mode, rows, obs, action, t_fx, t_fz, meas, fz_static, transfer_per_ax, fx_scale):
    """The v1 features after the v0 layout (already written): the last action (on [-1, 1]) and
    each wheel's friction use Fx / Fz. Estimated and measured modes: Fx of the observation and
    Fz = static load + longitudinal transfer from the measured ax (at least 10 % of static); true
    mode: the plant's Fx and Fz."""
    for n in rows:
        o = obs[n]
        for i in range(4):
            o[ACT0 + i] = action[n, i]
            if mode == MODE_TRUE:
                fx, fz = t_fx[n, i], t_fz[n, i]
            else:
                sign = -1.0 if i < 2 else 1.0
                fx = o[FX0 + i] * fx_scale
                fz = fz_static[i] + sign * transfer_per_ax * meas[n, 0]
            fz = max(fz, 0.1 * fz_static[i])
            o[MU0 + i] = min(max(fx / fz, -O.OBS_LIMIT), O.OBS_LIMIT)


@njit(cache=True)
def reward_v1(reward, wheel_charge, acc, prev_dist, action, prev_action, heading_err, demand, steer, steps, max_steps,
              w_dist, w_util, w_lock, w_slip, w_yaw, w_heading, w_jerk, dt, wheelbase, understeer, g, rw,
              lock_slip, lock_speed, stop_speed, peak_mu, peak_slip, rule, t_vx, t_vy, t_r, t_slip, t_fx, t_fz, t_dist):
    """ABS-v1 reward from truth (see ``abs_env.interface.RewardWeightsV1``); runs before
    :func:`reward_and_bookkeeping`, which then updates prev_dist, prev_action, steps and the
    accumulators (the truncation test here is the one it makes). heading_err (N,) integrates
    r - r_intended. wheel_charge (N, 4) receives each wheel's own charge, τ (utilisation *
    shortfall_i + lock * locked_i + slip * slip_error_i), of which the reward holds the mean over
    the wheels."""
    for n in range(t_vx.shape[0]):
        a = acc[n]
        braking = not math.isnan(a[A_ONSET])
        for i in range(4):
            braking = braking or demand[n, i] > 0.0
        moved = t_dist[n] - prev_dist[n] if braking else 0.0
        vx = t_vx[n]
        fast = vx > lock_speed
        moving = vx > stop_speed
        ideal = max(a[A_IDEAL], MIN_IDEAL)
        tau = dt * max(a[A_SPEED0], 0.1) / (2.0 * ideal)  # this step's share of the ideal stop's duration
        charges = 0.0
        for i in range(4):
            locked = 1.0 if fast and t_slip[n, i] > lock_slip else 0.0
            shortfall = 0.0
            slip_error = 0.0
            if moving and braking:
                target = min(peak_mu[n, rule[n, i]] * t_fz[n, i], demand[n, i] / rw)
                if target > 1.0:  # N: below this the wheel is asked for no force
                    shortfall = min(max(1.0 - t_fx[n, i] / target, 0.0), 1.0)
                if demand[n, i] > 0.0:
                    best = max(peak_slip[n, rule[n, i]], 1e-3)
                    slip_error = min(abs(t_slip[n, i] - best) / best, 1.0)
            wheel_charge[n, i] = tau * (w_util * shortfall + w_lock * locked + w_slip * slip_error)
            charges += wheel_charge[n, i]
        intended = vx * steer[n] / (wheelbase + understeer * vx * vx / g)
        yaw_err = t_r[n] - intended
        heading_err[n] += yaw_err * dt
        jerk = 0.0
        for i in range(4):
            jerk += (action[n, i] - prev_action[n, i]) ** 2
        reward[n] = -(w_dist * moved / ideal + 0.25 * charges
                      + tau * (w_yaw * abs(yaw_err) + w_heading * abs(heading_err[n])) + w_jerk * jerk)
        speed = math.hypot(vx, t_vy[n])
        if speed >= stop_speed and steps[n] + 1 >= max_steps[n]:  # truncated before the stop: the rest of it,
            mu = 0.0  # at the best the surfaces under the wheels allow, is charged now
            for i in range(4):
                mu += 0.25 * peak_mu[n, rule[n, i]]
            reward[n] -= w_dist * speed * speed / (2.0 * max(mu, 0.01) * g) / ideal
