"""The estimator's model matrices: held wheels and the combined-slip width of the lateral link."""

import numpy as np

import estimators as E

P = E.EstimatorParams()
T = 0.01


def model(omega, Fx, Tb, vx=20.0):
    """Matrices of the observable variant for one vehicle at speed vx with the given wheel states."""
    X = np.array([[vx, 0.0, 0.0, *omega, *Fx, 0.0, 0.0]])
    y = np.array([[0.0, 0.0, 0.0, *omega]])
    return E.linear_model(X, np.array([Tb]), y, 0.0, P, T, "observable")


def test_wheel_row_while_turning_and_while_held():
    # fl, fr roll (the brake only slows them); rl is locked (measured torque above Rw Fx);
    # rr is stopped within the period by a torque larger than Rw Fx + Iw ω / T
    omega = [60.0, 60.0, 0.0, 0.5]
    Fx = [1500.0, 1500.0, 1000.0, 1000.0]
    Tb = [700.0, 700.0, 700.0, 700.0]
    A, b, *_ = (m[0] for m in model(omega, Fx, Tb))
    for i in (0, 1):
        row = np.zeros(13)
        row[3 + i], row[7 + i] = 1.0, T * P.Rw / P.Iw
        np.testing.assert_array_equal(A[3 + i], row)
        assert b[3 + i] == -T * Tb[i] / P.Iw
    for i in (2, 3):
        assert np.all(A[3 + i] == 0.0) and b[3 + i] == 0.0, i
    # a stopped wheel whose force exceeds the brake torque spins up: the wheel equation again
    A, b, *_ = (m[0] for m in model([60.0, 60.0, 0.0, 0.0], Fx, [700.0, 700.0, 200.0, 200.0]))
    assert A[5, 9] == T * P.Rw / P.Iw and b[5] == -T * 200.0 / P.Iw


def test_lateral_link_opens_when_an_axle_slides():
    Fx = [1500.0, 1500.0, 1000.0, 1000.0]
    rolling = model([60.0, 60.0, 60.0, 60.0], Fx, [0.0] * 4, vx=19.8)[4][0]
    locked = model([60.0, 60.0, 0.0, 60.0], Fx, [0.0] * 4, vx=19.8)[4][0]
    loads = 2.0 * P.wheel_loads[[0, 2]]
    assert locked[11, 11] == rolling[11, 11]  # the front axle is unaffected
    excess = 1.0 - P.link_slip_range
    np.testing.assert_allclose(locked[12, 12] - rolling[12, 12], loads[1] * P.link_lat_slip_gain * excess)
    assert rolling[12, 12] < 1.1 * loads[1] * (P.link_lat_std + P.link_lat_gain)


def test_speed_link_opens_on_a_saturated_braked_wheel():
    """A braked wheel at 12 % slip carrying 5 % of its load (ice) is saturated: the link is off.
    The same slip at the linear tire's force, or with the brake released, keeps its width."""
    vx, s = 20.0, 0.12
    omega = [vx * (1.0 - s) / P.Rw] * 4
    loads = P.wheel_loads
    ice = [0.05 * fz for fz in loads]
    linear = [P.slip_stiffness * s * fz for fz in loads]
    braked, released = [300.0] * 4, [0.0] * 4
    Dv_ice = model(omega, ice, braked, vx)[4][0]
    Dv_linear = model(omega, linear, braked, vx)[4][0]
    Dv_free = model(omega, ice, released, vx)[4][0]
    for i in range(4):
        row = 7 + i
        excess = s - P.link_slip_range
        base = P.link_speed_std + vx * (P.link_slip_std + P.link_slip_gain * excess)
        rho = ice[i] / (P.mu_max * loads[i])
        np.testing.assert_allclose(Dv_free[row, row], base + vx * P.link_force_gain * rho**2)
        sat = s - P.link_sat_ratio * 0.05 / P.slip_stiffness - 3.0 * P.Rw * P.sigma_omega / vx
        np.testing.assert_allclose(Dv_ice[row, row] - Dv_free[row, row], vx * P.link_sat_gain * sat)
        assert Dv_ice[row, row] > 10.0 * Dv_free[row, row]  # effectively no speed information
        rho = linear[i] / (P.mu_max * loads[i])
        np.testing.assert_allclose(Dv_linear[row, row], base + vx * P.link_force_gain * rho**2)


def test_speed_link_keeps_its_weight_for_a_wheel_faster_than_the_estimate():
    """With brakes only no wheel outruns the car: for a wheel 12 % faster than the estimate the
    link's growth with slip stops at three wheel-speed noise stds; 12 % slower widens it fully."""
    vx = 20.0
    ahead = model([vx * 1.12 / P.Rw] * 4, [0.0] * 4, [0.0] * 4, vx)[4][0]
    behind = model([vx * 0.88 / P.Rw] * 4, [0.0] * 4, [0.0] * 4, vx)[4][0]
    rolling = model([vx / P.Rw] * 4, [0.0] * 4, [0.0] * 4, vx)[4][0]
    noise = 3.0 * P.Rw * P.sigma_omega / vx
    for row in range(7, 11):
        np.testing.assert_allclose(ahead[row, row], rolling[row, row] + vx * P.link_slip_gain * noise, rtol=1e-6)
        assert behind[row, row] > 5.0 * ahead[row, row]


def test_speed_estimate_is_projected_onto_forward_motion():
    est = E.SquareRootEKF()
    est.reset(vx0=0.05, omega0=0.0, Fx0=0.0)
    y = np.array([[-3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]])  # a strong deceleration with every wheel stopped
    for _ in range(50):
        out = est.step(np.full((1, 4), 500.0), y, 0.0)
        assert out["vx"][0] >= 0.0


def test_step_entries_rewritten_on_every_step():
    # the one-vehicle and lane kernels keep the model arrays from step to step and set them up once
    # (zeros and constant entries): each build must write every other entry that a state can make
    # nonzero (held wheels both ways)
    p = E.model.VARIANTS["observable"]
    A, b, bw, C, dv, y_kept = np.zeros((13, 13)), np.zeros(13), np.zeros(13), np.zeros((p, 13)), np.zeros(p), np.zeros(p)
    E.model.build_constant_entries(P.packed(T), p, A, bw, C, dv)
    states = [([60.0, 60.0, 0.0, 0.5], [1500.0, 1500.0, 1000.0, 1000.0], [700.0] * 4, 20.0),
              ([60.0, 60.0, 60.0, 60.0], [1500.0, -200.0, 1000.0, 1000.0], [0.0] * 4, 19.8),
              ([0.0, 0.0, 0.0, 0.0], [3000.0, 3000.0, 2000.0, 2000.0], [900.0] * 4, 0.2),
              ([60.0, 10.0, 60.0, 60.0], [1500.0, 1500.0, 1000.0, 1000.0], [700.0, 0.0, 700.0, 0.0], 20.0)]
    for omega, Fx, Tb, vx in states + states[::-1]:
        X = np.array([vx, 0.5, 0.1, *omega, *Fx, 800.0, -400.0])
        y = np.array([-5.0, 1.0, 0.1, *omega])
        E.model.build_step_entries(X, np.array(Tb), y, 0.05, P.packed(T), p, A, b, C, dv, y_kept)
        A1, b1, Bw1, C1, Dv1, y1 = (m[0] for m in E.linear_model(X, np.array(Tb), y, 0.05, P, T, "observable"))
        for got, want in zip((A, b, bw, C, dv, y_kept), (A1, b1, np.diag(Bw1), C1, np.diag(Dv1), y1)):
            np.testing.assert_array_equal(got, want)
