"""Truth-dynamics tests: MRP utilities, orbits, relative motion, attitude, presets and truth.

Every check compares against an independent reference: scipy's Rotation, analytic solutions
(Kepler, Clohessy-Wiltshire ODE, axisymmetric torque-free motion, J2 node regression, pitch
libration), conservation laws, or finite differences.
Run from the repository root: PYTHONPATH=sim python -m pytest tests/python/test_sim_dynamics.py -q
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from stereonav.sim import attitude, mrp, orbits, relative, scenario

# --------------------------------------------------------------------------------------
# MRP utilities vs scipy (scipy as_matrix() is the ACTIVE rotation = transpose of our passive DCM)
# --------------------------------------------------------------------------------------

RNG_ROT = Rotation.random(500, random_state=12345)
vec3 = st.lists(st.floats(-3.0, 3.0, allow_nan=False), min_size=3, max_size=3).map(np.array)


def test_mrp_to_dcm_is_transpose_of_scipy_active_matrix():
    sigma = RNG_ROT.as_mrp()
    C = mrp.mrp_to_dcm(sigma)
    np.testing.assert_allclose(C, np.swapaxes(RNG_ROT.as_matrix(), -1, -2), atol=1e-14)
    # passive: the components of the rotated frame's first axis, seen in N, are row 0 of C
    np.testing.assert_allclose(C @ np.swapaxes(C, -1, -2), np.broadcast_to(np.eye(3), C.shape), atol=1e-14)
    np.testing.assert_allclose(np.linalg.det(C), 1.0, atol=1e-13)


def test_mrp_to_dcm_paper000_eq12_small_rotation_about_z():
    # passive rotation by +phi about z: v_B = [[c, s, 0], [-s, c, 0], [0, 0, 1]] v_N
    phi = 0.3
    C = mrp.mrp_to_dcm([0.0, 0.0, math.tan(phi / 4.0)])
    np.testing.assert_allclose(C, [[math.cos(phi), math.sin(phi), 0], [-math.sin(phi), math.cos(phi), 0], [0, 0, 1]], atol=1e-15)


@settings(max_examples=200, deadline=None)
@given(vec3)
def test_dcm_to_mrp_round_trip_returns_short_set(s):
    back = mrp.dcm_to_mrp(mrp.mrp_to_dcm(s))
    assert np.linalg.norm(back) <= 1.0 + 1e-12
    np.testing.assert_allclose(mrp.mrp_to_dcm(back), mrp.mrp_to_dcm(s), atol=1e-12)
    if np.linalg.norm(s) < 0.999:
        np.testing.assert_allclose(back, s, atol=1e-12)


def test_dcm_to_mrp_near_180_degrees_matches_scipy():
    axes = Rotation.random(200, random_state=7).as_rotvec()
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    ang = np.pi - np.logspace(-9, -1, 200)
    R = Rotation.from_rotvec(axes * ang[:, None])
    s = mrp.dcm_to_mrp(np.swapaxes(R.as_matrix(), -1, -2))
    np.testing.assert_allclose(mrp.principal_angle(s), ang, atol=1e-8)
    np.testing.assert_allclose(mrp.mrp_to_dcm(s), np.swapaxes(R.as_matrix(), -1, -2), atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(vec3.filter(lambda v: np.linalg.norm(v) > 1e-3))
def test_shadow_set_same_attitude_and_involution(s):
    sh = mrp.mrp_shadow(s)
    np.testing.assert_allclose(mrp.mrp_to_dcm(sh), mrp.mrp_to_dcm(s), atol=1e-11)
    np.testing.assert_allclose(mrp.mrp_shadow(sh), s, rtol=1e-12, atol=1e-12)
    assert np.linalg.norm(mrp.mrp_short(s)) <= 1.0 + 1e-12


def test_shadow_of_zero_raises():
    with pytest.raises(ValueError, match="infinity"):
        mrp.mrp_shadow([0.0, 0.0, 0.0])


def test_compose_basilisk_convention_vs_dcm_and_scipy():
    s1 = RNG_ROT.as_mrp()
    R2 = Rotation.random(500, random_state=99)
    s2 = R2.as_mrp()
    c = mrp.mrp_compose(s1, s2)
    # C(compose(s1, s2)) = C(s2) C(s1)
    np.testing.assert_allclose(mrp.mrp_to_dcm(c), mrp.mrp_to_dcm(s2) @ mrp.mrp_to_dcm(s1), atol=1e-12)
    # active: R_total = R1 R2  (scipy's R1 * R2)
    ref = (RNG_ROT * R2).as_mrp()
    np.testing.assert_allclose(mrp.mrp_to_dcm(c), mrp.mrp_to_dcm(ref), atol=1e-12)
    assert np.all(np.linalg.norm(c, axis=-1) <= 1.0 + 1e-12)


@settings(max_examples=200, deadline=None)
@given(vec3, vec3)
def test_compose_property_including_near_360_degrees(a, b):
    c = mrp.mrp_compose(a, b)
    assert np.all(np.isfinite(c))
    np.testing.assert_allclose(mrp.mrp_to_dcm(c), mrp.mrp_to_dcm(b) @ mrp.mrp_to_dcm(a), atol=1e-10)


def test_compose_denominator_singularity_and_inverse():
    s = np.array([0.999, 0.0, 0.0])  # two ~179.9 deg rotations about x -> ~359.8 deg = small rotation
    c = mrp.mrp_compose(s, s)
    np.testing.assert_allclose(mrp.mrp_to_dcm(c), mrp.mrp_to_dcm(s) @ mrp.mrp_to_dcm(s), atol=1e-12)
    s1 = RNG_ROT.as_mrp()
    np.testing.assert_allclose(mrp.mrp_compose(s1, -s1), 0.0, atol=1e-14)


def test_bmat_matches_dcm_kinematics_finite_difference():
    # passive DCM kinematics dC/dt = -[w x] C (S&J eq 3.27); check d sigma/dt = B w / 4
    rng = np.random.default_rng(3)
    for _ in range(20):
        s = rng.uniform(-0.6, 0.6, 3)
        w = rng.normal(size=3)
        h = 1e-6
        C = mrp.mrp_to_dcm(s)
        Cp = Rotation.from_rotvec(w * h).as_matrix().T @ C  # exp(-[w x] h) C
        Cm = Rotation.from_rotvec(-w * h).as_matrix().T @ C
        ds = (mrp.dcm_to_mrp(Cp) - mrp.dcm_to_mrp(Cm)) / (2 * h)
        np.testing.assert_allclose(ds, 0.25 * mrp.mrp_bmat(s) @ w, atol=1e-8)


def test_principal_angle_and_quaternions_vs_scipy():
    s = RNG_ROT.as_mrp()
    np.testing.assert_allclose(mrp.principal_angle(s), RNG_ROT.magnitude(), atol=1e-12)
    np.testing.assert_allclose(mrp.principal_angle(mrp.mrp_shadow(s)), RNG_ROT.magnitude(), atol=1e-12)
    q_sc = RNG_ROT.as_quat()  # scalar-last (x, y, z, w)
    q_ref = np.concatenate([q_sc[:, 3:], q_sc[:, :3]], axis=1)
    q_ref *= np.sign(q_ref[:, :1])
    np.testing.assert_allclose(mrp.mrp_to_quat(s), q_ref, atol=1e-13)
    np.testing.assert_allclose(mrp.quat_to_mrp(q_ref), s, atol=1e-13)
    np.testing.assert_allclose(mrp.quat_to_mrp(-q_ref), s, atol=1e-13)  # sign-insensitive
    np.testing.assert_allclose(mrp.dcm_to_quat(mrp.mrp_to_dcm(s)), q_ref, atol=1e-12)


def test_mrp_shape_validation():
    with pytest.raises(ValueError, match=r"\(\.\.\., 3\)"):
        mrp.mrp_to_dcm([1.0, 2.0])
    with pytest.raises(ValueError, match=r"\(\.\.\., 3, 3\)"):
        mrp.dcm_to_mrp(np.eye(4))
    with pytest.raises(ValueError, match=r"\(\.\.\., 4\)"):
        mrp.quat_to_mrp([1.0, 0.0, 0.0])


# --------------------------------------------------------------------------------------
# Orbits
# --------------------------------------------------------------------------------------


def test_kepler_equation_residual():
    M = np.linspace(-10, 10, 401)
    for e in (0.0, 0.001105, 0.3, 0.9):
        E = orbits.solve_kepler(M, e)
        np.testing.assert_allclose(E - e * np.sin(E), M, atol=1e-12)
    with pytest.raises(ValueError):
        orbits.solve_kepler(0.1, 1.0)


def test_elements_round_trip_and_vis_viva():
    rng = np.random.default_rng(5)
    n = 300
    a = rng.uniform(6.7e6, 4.2e7, n)
    e = rng.uniform(0.001, 0.7, n)
    i = rng.uniform(0.05, 3.0, n)
    raan, argp, M = (rng.uniform(0, 2 * np.pi, n) for _ in range(3))
    r, v = orbits.elements_to_rv(a, e, i, raan, argp, M)
    # independent: vis-viva and |h| = sqrt(mu p)
    np.testing.assert_allclose(np.sum(v * v, 1), orbits.MU_EARTH * (2 / np.linalg.norm(r, axis=1) - 1 / a), rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(np.cross(r, v), axis=1), np.sqrt(orbits.MU_EARTH * a * (1 - e**2)), rtol=1e-12)
    back = orbits.rv_to_elements(r, v)
    for x, y in zip(back[:3], (a, e, i)):
        np.testing.assert_allclose(x, y, rtol=1e-9)
    for x, y in zip(back[3:], (raan, argp, M)):
        np.testing.assert_allclose(np.angle(np.exp(1j * (x - y))), 0.0, atol=1e-8)


def test_two_body_period_closure_and_energy():
    a = orbits.R_EARTH + 400e3
    r0, v0 = orbits.elements_to_rv(a, 0.01, 0.9, 0.3, 0.5, 1.0)
    T = 2 * np.pi / orbits.mean_motion(a)
    t = np.linspace(0.0, T, 50)
    r, v = orbits.propagate(r0, v0, t, j2=False)
    assert np.linalg.norm(r[-1] - r0) < 1e-3  # [m] after one period (measured ~2e-5 m)
    eps = np.sum(v * v, 1) / 2 - orbits.MU_EARTH / np.linalg.norm(r, axis=1)
    assert np.max(np.abs(eps / eps[0] - 1)) < 1e-11


def test_j2_secular_raan_drift_matches_theory_within_1_percent():
    a0, e0, i0 = orbits.R_EARTH + 400e3, 0.001, math.radians(51.6)
    r0, v0 = orbits.elements_to_rv(a0, e0, i0, 0.3, 0.5, 1.0)
    T = 2 * np.pi / orbits.mean_motion(a0)
    t = np.linspace(0.0, 10 * T, 2001)  # 10 orbits, ~15 h
    r, v = orbits.propagate(r0, v0, t, j2=True)
    a, e, i, raan, _, _ = orbits.rv_to_elements(r, v)
    slope = np.polyfit(t, np.unwrap(raan), 1)[0]
    # theory with the orbit-averaged (mean) a, e, i: -3/2 n J2 (R/p)^2 cos i
    expected = -1.5 * orbits.mean_motion(a.mean()) * orbits.J2 * (orbits.R_EARTH / (a.mean() * (1 - e.mean() ** 2))) ** 2 * np.cos(i.mean())
    assert slope / expected == pytest.approx(1.0, abs=0.01)  # measured ratio 1.00004
    assert slope / orbits.raan_rate_j2(a0, e0, i0) == pytest.approx(1.0, abs=0.01)  # osculating a0: 0.9965


def test_propagate_stacked_states_and_validation():
    rc, vc = orbits.circular_orbit_rv(400e3, 0.9)
    t = np.linspace(0, 100, 11)
    r, v = orbits.propagate(np.stack([rc, rc * 1.001]), np.stack([vc, vc]), t)
    assert r.shape == (11, 2, 3) and v.shape == (11, 2, 3)
    r1, _ = orbits.propagate(rc, vc, t)
    np.testing.assert_allclose(r[:, 0], r1, atol=1e-5)
    with pytest.raises(ValueError, match="increasing"):
        orbits.propagate(rc, vc, [0.0, 2.0, 1.0])
    with pytest.raises(ValueError, match="r0_N"):
        orbits.propagate(rc[:2], vc, t)


# --------------------------------------------------------------------------------------
# Relative motion
# --------------------------------------------------------------------------------------


def _pair_400km(rho0_H, rhod0_H, t, j2=False):
    """Chief on a circular 400 km orbit, deputy at the Hill-frame state; returns Hill-frame truth."""
    rc0, vc0 = orbits.circular_orbit_rv(400e3, math.radians(51.6), 0.2, 0.4)
    rd0, vd0 = relative.relative_to_inertial(rho0_H, rhod0_H, rc0, vc0)
    r, v = orbits.propagate(np.stack([rc0, rd0]), np.stack([vc0, vd0]), t, j2=j2)
    return r, v


def test_cw_vs_two_orbit_difference_200s_at_400km():
    t = np.arange(0.0, 200.0 + 1e-9, 0.1)
    rho0, rhod0 = np.array([20.0, 80.0, 5.0]), np.array([-0.01, -0.41, -0.02])
    r, v = _pair_400km(rho0, rhod0, t)
    rho, rhod = relative.relative_from_orbits(r[:, 0], v[:, 0], r[:, 1], v[:, 1])
    n = orbits.mean_motion(orbits.R_EARTH + 400e3)
    x, xd = relative.cw_propagate(rho0, rhod0, n, t)
    # Documented bound: the neglected second-order gravity term is ~ 3/2 n^2 rho^2 / R; over T it
    # displaces by ~ 3/4 n^2 rho^2 T^2 / R. Allow 4x that (= 3 n^2 rho^2 T^2 / R = 1.5e-4 m here)
    # plus 1e-5 m integration floor. Measured: 1.7e-5 m, 1.2e-7 m/s.
    rho_max, R, T = np.linalg.norm(rho, axis=1).max(), orbits.R_EARTH + 400e3, t[-1]
    bound = 3 * n**2 * rho_max**2 * T**2 / R + 1e-5
    assert np.abs(rho - x).max() < bound
    assert np.abs(rhod - xd).max() < bound / T * 4
    assert np.abs(rho - x).max() < 1e-4


def test_cw_closed_form_satisfies_cw_odes():
    n = 1.1e-3
    t = np.linspace(0, 6000, 60001)
    x, xd = relative.cw_propagate(np.array([10.0, -20.0, 3.0]), np.array([0.01, 0.02, -0.03]), n, t)
    h = t[1] - t[0]
    acc = np.gradient(xd, h, axis=0)
    np.testing.assert_allclose(np.gradient(x, h, axis=0)[1:-1], xd[1:-1], atol=1e-7)
    res = np.stack([acc[:, 0] - 3 * n**2 * x[:, 0] - 2 * n * xd[:, 1], acc[:, 1] + 2 * n * xd[:, 0], acc[:, 2] + n**2 * x[:, 2]], axis=1)
    assert np.abs(res[1:-1]).max() < 1e-9


def test_inertial_linear_model_paper002_eq4_vs_two_orbit_difference():
    t = np.arange(0.0, 200.0 + 1e-9, 1.0)
    r, v = _pair_400km(np.array([20.0, 80.0, 5.0]), np.array([-0.01, -0.41, -0.02]), t)
    x0 = np.concatenate([r[0, 1] - r[0, 0], v[0, 1] - v[0, 0]])
    rho_N, rhod_N = relative.inertial_linear_propagate(x0, r[:, 0], t)
    # same second-order bound as the CW test (measured 1.3e-5 m)
    assert np.abs(rho_N - (r[:, 1] - r[:, 0])).max() < 1e-4
    assert np.abs(rhod_N - (v[:, 1] - v[:, 0])).max() < 1e-6


def test_hill_frame_axes_transport_theorem_round_trip():
    rc, vc = orbits.elements_to_rv(7.0e6, 0.05, 0.7, 0.1, 0.2, 0.3)
    C = relative.dcm_HN(rc, vc)
    np.testing.assert_allclose(C @ C.T, np.eye(3), atol=1e-14)
    np.testing.assert_allclose(C[0], rc / np.linalg.norm(rc), atol=1e-15)  # x_H radial
    h = np.cross(rc, vc)
    np.testing.assert_allclose(C[2], h / np.linalg.norm(h), atol=1e-15)  # z_H orbit normal
    assert C[1] @ vc > 0  # y_H along-track
    rho, rhod = np.array([1.0, 2.0, 3.0]), np.array([0.1, -0.2, 0.3])
    rd, vd = relative.relative_to_inertial(rho, rhod, rc, vc)
    back = relative.relative_from_orbits(rc, vc, rd, vd)
    np.testing.assert_allclose(back[0], rho, atol=1e-8)
    np.testing.assert_allclose(back[1], rhod, atol=1e-11)
    # transport theorem vs finite differences of the rotating-frame components
    h = 0.5
    rv = orbits.propagate(np.stack([rc, rd]), np.stack([vc, vd]), [0.0, h, 2 * h], j2=False)
    rho_t, _ = relative.relative_from_orbits(rv[0][:, 0], rv[1][:, 0], rv[0][:, 1], rv[1][:, 1])
    np.testing.assert_allclose((-3 * rho_t[0] + 4 * rho_t[1] - rho_t[2]) / (2 * h), rhod, atol=1e-6)


def test_camera_frame_along_track_convention():
    rc, vc = orbits.circular_orbit_rv(400e3, 0.9, 0.3, 1.1)
    C_CN = relative.dcm_CN_from_body(relative.dcm_BN_from_lvlh(rc, vc, "along_track"))
    np.testing.assert_allclose(np.linalg.det(C_CN), 1.0, atol=1e-14)
    np.testing.assert_allclose(C_CN[0], vc / np.linalg.norm(vc), atol=1e-12)  # boresight along-track
    np.testing.assert_allclose(C_CN[1], rc / np.linalg.norm(rc), atol=1e-12)  # baseline radial up
    h = np.cross(rc, vc)
    np.testing.assert_allclose(C_CN[2], -h / np.linalg.norm(h), atol=1e-12)  # image v = -orbit normal
    with pytest.raises(ValueError, match="pointing"):
        relative.dcm_BN_from_lvlh(rc, vc, "sideways")


# --------------------------------------------------------------------------------------
# Attitude
# --------------------------------------------------------------------------------------

T_ATT = np.arange(0.0, 200.0 + 1e-9, 0.1)


def test_torque_free_energy_and_momentum_conserved_with_shadow_switches():
    I = np.array([0.08, 0.4, 0.3])  # triaxial: a general tumble
    w0 = np.radians([2.0, 4.0, 4.0])
    s, w = attitude.propagate([0.1, -0.2, 0.3], w0, I, T_ATT)
    assert s.shape == (T_ATT.size, 3) and w.shape == (T_ATT.size, 3)
    assert np.linalg.norm(s, axis=1).max() <= 1.0 + 1e-9
    assert np.any(np.linalg.norm(s, axis=1) > 0.99)  # passed through shadow switches
    E = attitude.kinetic_energy(w, I)
    H = attitude.angular_momentum_N(s, w, I)
    assert np.abs(E / E[0] - 1).max() < 1e-9  # measured ~2e-15
    assert (np.linalg.norm(H - H[0], axis=1) / np.linalg.norm(H[0])).max() < 1e-9  # measured ~2e-10


def test_axisymmetric_rates_and_attitude_match_analytic_solution():
    I = np.array([0.08, 0.4, 0.4])  # debris cylinder, symmetric about x
    w0 = np.radians([3.0, 4.0, 4.0])  # omega_x != 0 so the transverse rate precesses
    s0 = np.array([0.05, 0.1, -0.2])
    s, w = attitude.propagate(s0, w0, I, T_ATT)
    np.testing.assert_allclose(w, attitude.axisymmetric_torque_free(w0, I, T_ATT), atol=1e-11)
    # attitude: R_NB(t) = Rot(h_N, Omega_p t) R_NB(0) Rot(x_B, Omega_s t), Omega_p = |H|/I_t,
    # Omega_s = omega_x (I_t - I_a)/I_t (S&J section 4.4.3), built with scipy (active rotations)
    H_N = attitude.angular_momentum_N(s0, w0, I)
    Op, Os = np.linalg.norm(H_N) / I[1], w0[0] * (I[1] - I[0]) / I[1]
    R0 = Rotation.from_matrix(mrp.mrp_to_dcm(s0).T)
    R = Rotation.from_rotvec(np.outer(Op * T_ATT, H_N / np.linalg.norm(H_N))) * R0 * Rotation.from_rotvec(np.outer(Os * T_ATT, [1, 0, 0]))
    err = mrp.principal_angle(mrp.mrp_compose(s, -Rotation.from_matrix(R.as_matrix()).as_mrp()))
    assert err.max() < 1e-9  # [rad]
    # omega_x = 0 (the preset): uniform spin about a fixed transverse axis
    np.testing.assert_allclose(attitude.axisymmetric_torque_free(np.radians([0, 4, 4]), I, T_ATT), np.tile(np.radians([0, 4, 4]), (T_ATT.size, 1)))


def test_gravity_gradient_torque_closed_form_and_paper001_components():
    rng = np.random.default_rng(11)
    I = np.array([0.00405, 0.0146, 0.02])
    r_B = rng.normal(size=(50, 3)) * 7e6
    L = attitude.gravity_gradient_torque(r_B, I)
    R = np.linalg.norm(r_B, axis=1)
    a = r_B / R[:, None]  # a_i3 of paper 001 = local-vertical components in body axes
    k = 3 * orbits.MU_EARTH / R**3
    ref = np.stack([k * (I[2] - I[1]) * a[:, 1] * a[:, 2], k * (I[0] - I[2]) * a[:, 2] * a[:, 0], k * (I[1] - I[0]) * a[:, 0] * a[:, 1]], axis=1)
    np.testing.assert_allclose(L, ref, rtol=1e-12, atol=1e-25)
    # paper 001's printed 5 mu/R^3 on x would be 5/3 of this: make sure we are not that
    assert not np.allclose(L[:, 0], ref[:, 0] * 5 / 3)


def test_gravity_gradient_pitch_libration_frequency():
    # Equatorial circular orbit; body x along the local vertical (minimum inertia, stable),
    # z along the orbit normal (pitch axis). Small pitch theta: I_z theta'' = -3 n^2 (I_y - I_x) theta,
    # so omega_lib = n sqrt(3 (I_y - I_x) / I_z)  (the brief's sqrt(3 n^2 (I_z - I_x)/I_y) with y as pitch).
    I = np.array([0.08, 0.4, 0.35])
    R0 = orbits.R_EARTH + 400e3
    n = orbits.mean_motion(R0)
    t = np.arange(0.0, 2 * 2 * np.pi / n, 10.0)
    r_N = R0 * np.stack([np.cos(n * t), np.sin(n * t), np.zeros_like(t)], axis=1)
    th0 = math.radians(0.5)
    s, _ = attitude.propagate([0.0, 0.0, math.tan(th0 / 4)], [0.0, 0.0, n], I, t, r_N=r_N)
    C_BN = mrp.mrp_to_dcm(s)
    C_HN = relative.dcm_HN(r_N, np.stack([-np.sin(n * t), np.cos(n * t), np.zeros_like(t)], axis=1))
    C_BH = C_BN @ np.swapaxes(C_HN, 1, 2)
    theta = np.arctan2(C_BH[:, 0, 1], C_BH[:, 0, 0])
    assert np.abs(theta).max() < 1.01 * th0  # bounded: stable libration (sign check)
    w_lib = n * math.sqrt(3 * (I[1] - I[0]) / I[2])
    # fit theta = A cos(w t) (theta'(0) = 0): frequency from the zero crossings
    idx = np.nonzero(np.sign(theta[:-1]) != np.sign(theta[1:]))[0]
    zc = t[idx] - theta[idx] * (t[idx + 1] - t[idx]) / (theta[idx + 1] - theta[idx])
    w_meas = np.pi / np.mean(np.diff(zc))
    assert w_meas / w_lib == pytest.approx(1.0, abs=2e-3)


def test_attitude_input_validation():
    with pytest.raises(ValueError, match="r_N"):
        attitude.propagate([0, 0, 0], [0, 0, 0.1], [1, 2, 2], [0.0, 1.0, 2.0], r_N=np.zeros((2, 3)))
    with pytest.raises(ValueError, match="positive definite"):
        attitude.propagate([0, 0, 0], [0, 0, 0.1], [1, -2, 2], [0.0, 1.0])
    with pytest.raises(ValueError, match="axisymmetric"):
        attitude.axisymmetric_torque_free([0, 0, 0.1], [1, 2, 3], [0.0])


# --------------------------------------------------------------------------------------
# Presets and truth
# --------------------------------------------------------------------------------------


def test_all_presets_load_with_paper_values():
    names = scenario.list_presets()
    assert names == ["cubesat-separation", "debris-approach", "formation-flying", "formation-flying-close"]
    p = {n: scenario.load_preset(n) for n in names}
    d = p["debris-approach"]
    assert d["camera"]["focal_length_px"] == pytest.approx(6909.09, abs=0.01)
    assert d["target"]["inertia_kgm2"] == [0.08, 0.4, 0.4] and d["relative"]["r0_m"] == [80.0, 20.0, 5.0]
    assert d["target"]["landmarks"] == 60 and d["scenario"]["dt_s"] == 0.1
    # solid-cylinder consistency of the paper's inertia (DESIGN 5.2)
    tg = d["target"]
    assert 0.5 * tg["mass_kg"] * tg["radius_m"] ** 2 == pytest.approx(tg["inertia_kgm2"][0], rel=1e-3)
    assert tg["mass_kg"] * (3 * tg["radius_m"] ** 2 + tg["length_m"] ** 2) / 12 == pytest.approx(tg["inertia_kgm2"][1], rel=1e-3)
    # the virtual sensor covers the 170 deg cone
    cam = d["camera"]
    assert math.degrees(2 * math.atan(cam["cx_px"] / cam["focal_length_px"])) >= cam["fov_deg"]
    c = p["cubesat-separation"]
    assert c["orbit"]["altitude_km"] == 380.0 and c["target"]["inertia_kgm2"] == [0.00405, 0.0146, 0.0146]
    f = p["formation-flying"]
    assert f["camera"]["focal_length_mm"] == 125.0 and f["camera"]["baseline_m"] == 1.0
    assert f["filter"]["initial_position_error_m"] == 7.0


def test_formation_flying_camera_variants_all_four():
    combos = set()
    for v in ("f80_b0p5", "f80_b1", "f125_b0p5", "f125_b1"):
        cam = scenario.load_preset("formation-flying", {"camera.variant": v})["camera"]
        combos.add((cam["focal_length_mm"], cam["baseline_m"]))
        assert cam["pixel_pitch_um"] == 7.4 and cam["matching_noise_px"] == 0.5
        half = math.degrees(math.atan(1024 * cam["pixel_pitch_um"] * 1e-3 / cam["focal_length_mm"]))
        assert cam["fov_deg"] == pytest.approx(2 * half, abs=0.01)
    assert combos == {(80.0, 0.5), (80.0, 1.0), (125.0, 0.5), (125.0, 1.0)}
    # an explicit override wins over the variant
    cam = scenario.load_preset("formation-flying", {"camera.variant": "f80_b1", "camera.baseline_m": 0.7})["camera"]
    assert (cam["focal_length_mm"], cam["baseline_m"]) == (80.0, 0.7)
    with pytest.raises(scenario.PresetError, match=r'camera\.variant = "f99"'):
        scenario.load_preset("formation-flying", {"camera.variant": "f99"})


def test_bad_keys_and_values_name_the_key(tmp_path):
    with pytest.raises(scenario.PresetError, match=r"^camera\.baseline_m = -1: must be > 0$"):
        scenario.load_preset("debris-approach", {"camera.baseline_m": -1})
    with pytest.raises(scenario.PresetError, match=r"camera\.baseline_mm: unknown key"):
        scenario.load_preset("debris-approach", {"camera.baseline_mm": 0.3})
    with pytest.raises(scenario.PresetError, match=r"measurements\.inlier_ratio = 1\.5: must be <= 1"):
        scenario.load_preset("debris-approach", {"measurements.inlier_ratio": 1.5})
    with pytest.raises(scenario.PresetError, match=r"estimator\.method = \"slow\": must be one of"):
        scenario.load_preset("debris-approach", {"estimator.method": "slow"})
    with pytest.raises(scenario.PresetError, match=r"target\.inertia_kgm2 .*triangle"):
        scenario.load_preset("debris-approach", {"target.inertia_kgm2": [0.08, 0.4, 1.0]})
    with pytest.raises(scenario.PresetError, match=r"camera\.focal_length_px is derived"):
        scenario.load_preset("debris-approach", {"camera.focal_length_px": 7000.0})
    with pytest.raises(scenario.PresetError, match=r"montecarlo\.trials = 2\.5: must be an integer"):
        scenario.load_preset("debris-approach", {"montecarlo.trials": 2.5})
    text = (scenario.PRESET_DIR / "debris-approach.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("[target]\n", "[target]\ncolour = \"grey\"\n"))
    with pytest.raises(scenario.PresetError, match=r"target\.colour: unknown key"):
        scenario.load_preset(bad)
    bad.write_text(text.replace("length_m = 0.6", "# no length"))
    with pytest.raises(scenario.PresetError, match=r"target\.length_m: missing"):
        scenario.load_preset(bad)
    with pytest.raises(scenario.PresetError, match="available"):
        scenario.load_preset("no-such-preset")


def test_override_parsing():
    assert scenario.apply_override("camera.baseline_m=0.5") == {"camera.baseline_m": 0.5}
    o = scenario.apply_override("relative.r0_m = [60, 10, 2]", {"camera.baseline_m": 0.5})
    assert o == {"camera.baseline_m": 0.5, "relative.r0_m": [60, 10, 2]}
    assert scenario.apply_override("estimator.method=paper") == {"estimator.method": "paper"}  # bare word
    assert scenario.apply_override('target.shape="cuboid"') == {"target.shape": "cuboid"}
    with pytest.raises(scenario.PresetError, match="expected key=value"):
        scenario.apply_override("camera.baseline_m")
    with pytest.raises(scenario.PresetError, match="camera.nope: unknown key"):
        scenario.apply_override("camera.nope=1")
    p = scenario.load_preset("debris-approach", o)
    assert p["camera"]["baseline_m"] == 0.5 and p["relative"]["r0_m"] == [60.0, 10.0, 2.0]
    # a loaded preset can be re-loaded with more overrides
    p2 = scenario.load_preset(p, scenario.apply_override("scenario.duration_s=20"))
    assert p2["scenario"]["duration_s"] == 20.0 and p2["camera"]["baseline_m"] == 0.5


@pytest.fixture(scope="module")
def debris():
    p = scenario.load_preset("debris-approach")
    return p, scenario.simulate_truth(p, None)


def test_truth_initial_state_frames_and_consistency(debris):
    p, tr = debris
    K = int(round(p["scenario"]["duration_s"] / p["scenario"]["dt_s"])) + 1
    for a in (tr.r_TC_C, tr.v_TC_C, tr.sigma_TC, tr.omega_TC_T, tr.r_CN_N):
        assert a.shape == (K, 3)
    np.testing.assert_allclose(tr.dcm_CN @ tr.dcm_CN.T, np.eye(3), atol=1e-14)
    np.testing.assert_allclose(tr.r_TC_C[0], p["relative"]["r0_m"], atol=1e-9)
    np.testing.assert_allclose(tr.v_TC_C[0], p["relative"]["v0_mps"], atol=1e-12)
    np.testing.assert_allclose(tr.sigma_TC[0], p["target"]["sigma0"], atol=1e-14)
    np.testing.assert_allclose(tr.omega_TC_T[0], np.radians(p["target"]["omega0_deg_s"]), atol=1e-15)
    # v_TC_C is the derivative of r_TC_C (central differences)
    dt = tr.t[1] - tr.t[0]
    np.testing.assert_allclose(np.gradient(tr.r_TC_C, dt, axis=0)[1:-1], tr.v_TC_C[1:-1], atol=1e-7)
    # passive kinematics d[TC]/dt = -[omega_TC_T x][TC]
    C = mrp.mrp_to_dcm(tr.sigma_TC)
    dC = (C[2:] - C[:-2]) / (2 * dt)
    np.testing.assert_allclose(dC, -mrp.skew(tr.omega_TC_T[1:-1]) @ C[1:-1], atol=2e-6)
    # the deviation from a straight line is the differential gravity ~ n^2 r T^2 (~1 m), not more
    straight = np.asarray(p["relative"]["r0_m"]) + tr.t[:, None] * np.asarray(p["relative"]["v0_mps"])
    dev = np.abs(tr.r_TC_C - straight).max()
    assert 0.3 < dev < 3.0
    # landmarks: p_C = r_TC_C + [TC]^T l_T keeps rigid distances
    l_T = np.array([[0.3, 0.0, 0.0], [-0.3, 0.1155, 0.0]])
    p_C = tr.r_TC_C[:, None, :] + np.einsum("kji,nj->kni", C, l_T)
    np.testing.assert_allclose(np.linalg.norm(p_C[:, 0] - p_C[:, 1], axis=1), np.linalg.norm(l_T[0] - l_T[1]), atol=1e-12)


def test_truth_seeds_reproducible_and_dispersed():
    p = scenario.load_preset("cubesat-separation")
    a, b, c = scenario.simulate_truth(p, 7), scenario.simulate_truth(p, 7), scenario.simulate_truth(p, 8)
    np.testing.assert_array_equal(a.r_TC_C, b.r_TC_C)
    np.testing.assert_array_equal(a.sigma_TC, b.sigma_TC)
    assert np.abs(a.r_TC_C[0] - c.r_TC_C[0]).max() > 1e-4
    nominal = scenario.simulate_truth(p, None)
    assert nominal.r_TC_C[-1, 0] == pytest.approx(9.5, abs=0.01)  # <= 10 m at 10 s (paper 001)
    ang = np.degrees(mrp.principal_angle(a.sigma_TC[0]))
    assert 0 < ang < 5 * 5.0 * math.sqrt(3)


def test_formation_flying_truth_geometry():
    p = scenario.load_preset("formation-flying")
    tr = scenario.simulate_truth(p, None)
    rep = scenario.target_in_view_report(p, tr)
    assert rep["range_m"][0] == pytest.approx(36697.5, abs=1.0)
    assert rep["all_in_view"] and rep["max_off_boresight_deg"] < 0.85 * rep["half_angle_deg"]
    np.testing.assert_allclose(tr.sigma_TC, 0.0)


def test_debris_target_in_view_report(debris):
    p, tr = debris
    rep = scenario.target_in_view_report(p, tr)
    assert rep["half_angle_deg"] == 85.0
    assert rep["off_boresight_deg"][0] == pytest.approx(math.degrees(math.atan2(math.hypot(20, 5), 80)), abs=1e-6)
    # paper 000 assumption 4 fails at the end of the 200 s run: the target passes the camera plane.
    assert not rep["all_in_view"]
    assert 185.0 < rep["t_exit_s"] < 192.0  # measured 188.3 s (bounding sphere: 187.6 s)
    assert rep["t_edge_exit_s"] <= rep["t_exit_s"]
    assert np.all(rep["in_view"][tr.t < rep["t_exit_s"]])
    assert rep["off_boresight_end_deg"] > 90.0  # measured 99.5 deg
    assert 18.0 < rep["min_range_m"] < 21.0  # measured 19.2 m at 192.3 s


# --------------------------------------------------------------------------------------
# Truth accuracy budget (docs/montecarlo.md): the Euler-parameter propagation at the truth
# tolerances (attitude.TRUTH_RTOL / TRUTH_ATOL) against an independent reference, the MRP
# formulation with shadow-set switches (np.cross right-hand side, scipy's spline) at rtol = 1e-12.
# --------------------------------------------------------------------------------------


def _reference_attitude_mrp(sigma0, omega0, inertia, t, r_N, mu=orbits.MU_EARTH):
    """sigma' = 1/4 B(sigma) omega (S&J eq 3.163) + Euler + gravity gradient, DOP853 rtol = atol = 1e-12,
    shadow switch at |sigma| = 1 by a terminal event (the propagation used before the speed-up)."""
    from scipy.integrate import solve_ivp
    from scipy.interpolate import CubicSpline

    I = attitude.inertia_matrix(inertia)
    I_inv = np.linalg.inv(I)
    spline = CubicSpline(t, r_N, axis=0)

    def rhs(tt, y):
        s, w = y[:3], y[3:]
        sdot = 0.25 * ((1.0 - s @ s) * w + 2.0 * np.cross(s, w) + 2.0 * (s @ w) * s)
        r_B = mrp.mrp_to_dcm(s) @ spline(tt)
        R = np.linalg.norm(r_B)
        return np.concatenate([sdot, I_inv @ (-np.cross(w, I @ w) + 3.0 * mu / R**5 * np.cross(r_B, I @ r_B))])

    def leaves_short_set(_tt, y):
        return y[:3] @ y[:3] - 1.0

    leaves_short_set.terminal, leaves_short_set.direction = True, 1.0
    out = np.empty((t.size, 6))
    y = np.concatenate([mrp.mrp_short(np.asarray(sigma0, float)), omega0])
    out[0], k, t0, switches = y, 1, t[0], 0
    while k < t.size:
        sol = solve_ivp(rhs, (t0, t[-1]), y, method="DOP853", t_eval=t[k:], rtol=1e-12, atol=1e-12, events=leaves_short_set)
        out[k : k + sol.t.size] = sol.y.T
        k += sol.t.size
        if sol.status != 1:
            break
        t0, y = sol.t_events[0][0], sol.y_events[0][0].copy()
        y[:3] = -y[:3] / (y[:3] @ y[:3])
        switches += 1
    return mrp.mrp_short(out[:, :3]), out[:, 3:], switches


@pytest.mark.parametrize("overrides,seed", [({}, 1), ({}, 2),
                                            ({"montecarlo.omega_sigma_deg_s": 3.0, "target.inertia_kgm2": [0.15, 0.4, 0.3]}, 2)])
def test_truth_attitude_accuracy_budget_against_rtol_1e12(overrides, seed):
    p = scenario.load_preset("debris-approach", overrides)
    tr = scenario.simulate_truth(p, seed)
    sigma_TN = mrp.dcm_to_mrp(mrp.mrp_to_dcm(tr.sigma_TC) @ tr.dcm_CN)
    s_ref, w_ref, switches = _reference_attitude_mrp(sigma_TN[0], tr.omega_TC_T[0], p["target"]["inertia_kgm2"], tr.t, tr.r_TN_N)
    assert tr.t[-1] == pytest.approx(200.0) and switches >= 1  # the whole run, through shadow switches
    # budget: attitude error << 1e-4 rad over 200 s (the estimator's best per-pair error is ~2.4e-4 rad);
    # we hold it to 1e-8 rad (measured <= 1.0e-9 rad) and the rate to 1e-9 rad/s (measured <= 6e-11)
    att_err = mrp.principal_angle(mrp.mrp_compose(sigma_TN, -s_ref))
    assert att_err.max() < 1e-8
    assert np.abs(tr.omega_TC_T - w_ref).max() < 1e-9
    # the frame-to-frame increments the estimator is scored against: measured <= 3.2e-10 rad
    C, Cr = mrp.mrp_to_dcm(sigma_TN), mrp.mrp_to_dcm(s_ref)
    inc_err = mrp.principal_angle(mrp.dcm_to_mrp((C[1:] @ np.swapaxes(C[:-1], 1, 2)) @ np.swapaxes(Cr[1:] @ np.swapaxes(Cr[:-1], 1, 2), 1, 2)))
    assert inc_err.max() < 1e-9
    # and the Euler-parameter formulation at propagate's default 1e-12 is the MRP solution (measured <= 1e-10 rad)
    s12, w12 = attitude.propagate(sigma_TN[0], tr.omega_TC_T[0], p["target"]["inertia_kgm2"], tr.t, r_N=tr.r_TN_N)
    assert mrp.principal_angle(mrp.mrp_compose(s12, -s_ref)).max() < 1e-9
    assert np.abs(w12 - w_ref).max() < 1e-11


def test_fast_spline_position_matches_scipy_spline():
    from scipy.interpolate import CubicSpline

    t_uniform = np.arange(0.0, 200.0 + 1e-9, 0.1)  # the truth's frame grid
    r_orbit = np.stack([7e6 * np.cos(t_uniform / 900), 7e6 * np.sin(t_uniform / 900), 1e5 * np.sin(t_uniform / 300)], axis=1)
    t_ragged = np.sort(np.r_[0.0, 200.0, np.random.default_rng(1).uniform(0, 200, 300)])
    r_ragged = np.stack([np.cos(t_ragged), np.sin(t_ragged), t_ragged], axis=1)
    for tt, rr in ((t_uniform, r_orbit), (t_ragged, r_ragged)):
        spline = CubicSpline(tt, rr, axis=0)
        fast = attitude._fast_position(spline)
        q = np.r_[tt, np.random.default_rng(2).uniform(tt[0], tt[-1], 2000)]
        got = np.array([fast(x) for x in q])
        np.testing.assert_allclose(got, spline(q), rtol=1e-14, atol=1e-14 * np.abs(rr).max())
