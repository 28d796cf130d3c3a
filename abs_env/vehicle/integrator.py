"""Fixed-step RK4 over a batch of vehicles (compiled).

Inputs are held constant over a control step; the road friction under each wheel is
looked up at the start of every substep. After each substep a vehicle whose velocity and yaw
rate are each below the standstill speed or have just passed through zero, and whose brakes
hold any drive torque and have stopped (or can stop within the substep) their wheels, sticks:
it is set exactly to rest (static friction, see ``_hold_at_rest``); rest is an exact
equilibrium of the horizontal dynamics, so it stays there without creep or chatter until a
drive torque exceeds the brakes.
"""

import math

from numba import njit, prange

from abs_env.parallel import run_batch
from abs_env.road import RULE_GRAVITY, rule_under
from abs_env.steering import wheel_angle_commands
from abs_env.vehicle import layout as L
from abs_env.vehicle.dynamics import rhs
from abs_env.vehicle.outputs import pack_one

@njit(cache=True)
def _road_under(s, t, rules, count, p, mu, surf, rule, grav):
    """Rule index, surface shape and peak mu under each wheel centre; gravity per unit g in the
    road plane (along world x, y and into the road) of the rule under the CG."""
    c = math.cos(s[L.YAW])
    sn = math.sin(s[L.YAW])
    for i in range(4):
        x = s[L.X] + p[L.P_CX + i] * c - p[L.P_CY + i] * sn
        y = s[L.Y] + p[L.P_CX + i] * sn + p[L.P_CY + i] * c
        k = rule_under(rules, count, t, x, y)
        rule[i] = k
        surf[i] = int(rules[k, 5])
        mu[i] = rules[k, 6]
    k = rule_under(rules, count, t, s[L.X], s[L.Y]) if count > 1 else 0
    for j in range(3):
        grav[j] = rules[k, RULE_GRAVITY + j]


@njit(cache=True)
def _hold_at_rest(s, before, drive, p, dt, wk, mu, grav):
    """Static friction (Karnopp): stick the horizontal motion at rest once it has stopped.

    s: the state after a substep of dt seconds, before: the state before it. The body velocity
    and the yaw rate must each be below the standstill speed (|r| times the wheelbase) or have
    passed through zero within the substep; every brake must hold its wheel's drive torque and
    have stopped its wheel (below the standstill speed or through zero) or be able to stop it
    within the substep. Then the body velocities, the wheel spins and the tire deflections (which
    carry no force at rest on a level road) are set to zero, an exact equilibrium. A stop that
    passes through zero between two substeps sticks as well, so the threshold only decides how
    early the last few tenths of a millimetre are cut. On a slope (wk, mu: the substep's tire loads
    and peak friction, grav: gravity per unit g in the road plane) the brakes, and the friction
    under the wheels, must also hold the weight's component in the plane; a car that was at rest
    before the substep keeps its position (the stiction holds the slope's pull, which the tires'
    forces then do not show).
    """
    v_stop = p[L.P_VSTOP]
    u, v = s[L.U], s[L.V]
    if (abs(u) >= v_stop or abs(v) >= v_stop) and u * before[L.U] + v * before[L.V] > 0.0:
        return
    if abs(s[L.R]) * p[L.P_WB] >= v_stop and s[L.R] * before[L.R] > 0.0:
        return
    held = 0.0  # N: the brakes' spare torque at the ground, and the friction, under the wheels
    grip = 0.0
    for i in range(4):
        spare = s[L.TB + i] - abs(drive[i])  # N m the brake holds beyond the drive torque
        omega = s[L.OMEGA + i]
        if spare < 0.0 or (abs(omega) * p[L.P_RW] >= v_stop and omega * before[L.OMEGA + i] > 0.0
                           and p[L.P_IW] * abs(omega) > spare * dt):
            return
        held += spare / p[L.P_RW]
        grip += mu[i] * wk[L.K_FZ + i]
    pull = p[L.P_M] * p[L.P_G] * math.hypot(grav[0], grav[1])
    if pull > 0.0:
        if held < pull or grip < pull:
            return
        if before[L.U] == 0.0 and before[L.V] == 0.0 and before[L.R] == 0.0:
            s[L.X] = before[L.X]
            s[L.Y] = before[L.Y]
            s[L.YAW] = before[L.YAW]
    s[L.U] = 0.0
    s[L.V] = 0.0
    s[L.R] = 0.0
    for i in range(4):
        s[L.OMEGA + i] = 0.0
        s[L.KAPPA + i] = 0.0
        s[L.TALPHA + i] = 0.0


@njit(cache=True, inline="always")
def _advance_one(s, t, brake_cmd, steer, drive, rules, count, p, model, tp, dt, substeps, k, wk, mu, surf, rule, steer_cmd,
                 grav):
    steer_cmd[0], steer_cmd[1] = wheel_angle_commands(steer, p[L.P_ACK], p[L.P_WB], p[L.P_CY])
    k1, k2, k3, k4, tmp = k[0], k[1], k[2], k[3], k[4]
    _road_under(s, t, rules, count, p, mu, surf, rule, grav)
    for sub in range(substeps):
        if count > 1 and sub > 0:  # a uniform road needs no lookup after the first
            _road_under(s, t, rules, count, p, mu, surf, rule, grav)
        rhs(s, k1, wk, brake_cmd, steer_cmd, drive, mu, surf, p, model, tp, grav)
        for j in range(L.NS):
            tmp[j] = s[j] + 0.5 * dt * k1[j]
        rhs(tmp, k2, wk, brake_cmd, steer_cmd, drive, mu, surf, p, model, tp, grav)
        for j in range(L.NS):
            tmp[j] = s[j] + 0.5 * dt * k2[j]
        rhs(tmp, k3, wk, brake_cmd, steer_cmd, drive, mu, surf, p, model, tp, grav)
        for j in range(L.NS):
            tmp[j] = s[j] + dt * k3[j]
        rhs(tmp, k4, wk, brake_cmd, steer_cmd, drive, mu, surf, p, model, tp, grav)
        for j in range(L.NS):
            tmp[j] = s[j]
            s[j] += dt / 6.0 * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j])
        _hold_at_rest(s, tmp, drive, p, dt, wk, mu, grav)
        t += dt
    return t


@njit(cache=True)
def _advance_range(lo, hi, S, T, brake_cmd, steer, drive, rules, counts, p, model, tp, dt, substeps, K, WK, MU, SURF,
                   RULE, SC, GR):
    """Advance vehicles lo:hi by `substeps` RK4 steps of dt seconds (arguments as :func:`advance_batch`)."""
    for n in range(lo, hi):
        T[n] = _advance_one(S[n], T[n], brake_cmd[n], steer[n], drive[n], rules[n], counts[n], p[n], model, tp,
                            dt, substeps, K[n], WK[n], MU[n], SURF[n], RULE[n], SC[n], GR[n])


@njit(cache=True, parallel=True)
def _advance_chunks(chunks, S, *args):
    """:func:`_advance_range` over `chunks` chunks of the batch, on numba's threads."""
    N = S.shape[0]
    for c in prange(chunks):
        _advance_range(c * N // chunks, (c + 1) * N // chunks, S, *args)


def advance_batch(S, T, brake_cmd, steer, drive, rules, counts, p, model, tp, dt, substeps, K, WK, MU, SURF, RULE, SC,
                  GR):
    """Advance every vehicle by `substeps` RK4 steps of dt seconds (threads over vehicles for a
    large batch, :func:`abs_env.parallel.run_batch`).

    p: (N, NP) parameters; K: (N, 5, NS) RK4 stage scratch; WK, MU, SURF, RULE, SC (wheel-angle
    commands), GR (gravity in the road plane, (N, 3)): per-vehicle scratch.
    """
    run_batch(_advance_range, _advance_chunks, S.shape[0], S, T, brake_cmd, steer, drive, rules, counts, p, model, tp,
              dt, substeps, K, WK, MU, SURF, RULE, SC, GR)


@njit(cache=True)
def _evaluate_one(n, S, T, brake_cmd, steer, drive, rules, counts, p, model, tp, DS, WK, MU, SURF, RULE, SC, GR):
    pn = p[n]
    SC[n, 0], SC[n, 1] = wheel_angle_commands(steer[n], pn[L.P_ACK], pn[L.P_WB], pn[L.P_CY])
    _road_under(S[n], T[n], rules[n], counts[n], pn, MU[n], SURF[n], RULE[n], GR[n])
    rhs(S[n], DS[n], WK[n], brake_cmd[n], SC[n], drive[n], MU[n], SURF[n], pn, model, tp, GR[n])


@njit(cache=True)
def evaluate(S, T, brake_cmd, steer, drive, rules, counts, p, model, tp, DS, WK, MU, SURF, RULE, SC, GR):
    """Derivatives and per-corner quantities (work rows) at the current state of every vehicle."""
    for n in range(S.shape[0]):
        _evaluate_one(n, S, T, brake_cmd, steer, drive, rules, counts, p, model, tp, DS, WK, MU, SURF, RULE, SC, GR)


@njit(cache=True)
def _truth_range(lo, hi, S, T, brake_cmd, steer, drive, rules, counts, p, model, tp, DS, WK, MU, SURF, RULE, SC, GR,
                 out):
    """:func:`_evaluate_one`, then the public truth packed into out, for vehicles lo:hi."""
    for n in range(lo, hi):
        _evaluate_one(n, S, T, brake_cmd, steer, drive, rules, counts, p, model, tp, DS, WK, MU, SURF, RULE, SC, GR)
        pack_one(n, S, DS, WK, T, MU, SURF, RULE, p, out)


@njit(cache=True, parallel=True)
def _truth_chunks(chunks, S, *args):
    """:func:`_truth_range` over `chunks` chunks of the batch, on numba's threads."""
    N = S.shape[0]
    for c in prange(chunks):
        _truth_range(c * N // chunks, (c + 1) * N // chunks, S, *args)


def evaluate_truth(S, T, brake_cmd, steer, drive, rules, counts, p, model, tp, DS, WK, MU, SURF, RULE, SC, GR, out):
    """:func:`evaluate`, then the public truth packed into out (N, outputs.NT); threads over the
    vehicles of a large batch (:func:`abs_env.parallel.run_batch`)."""
    run_batch(_truth_range, _truth_chunks, S.shape[0], S, T, brake_cmd, steer, drive, rules, counts, p, model, tp, DS,
              WK, MU, SURF, RULE, SC, GR, out)
