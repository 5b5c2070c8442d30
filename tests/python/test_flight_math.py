"""stereonav.flight math against independent references: scipy's Rotation and closed forms.

scipy's Rotation.as_matrix() is the *active* rotation matrix R (v' = R v); the passive DCM of
Schaub/Basilisk (paper 000 eq 12) is its transpose for the same rotation vector. An MRP is
e tan(phi/4), with e, phi the principal axis and angle (scipy: as_mrp()).
"""
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

import stereonav.flight as f

finite = st.floats(-3.0, 3.0, allow_nan=False)
vec3 = arrays(np.float64, 3, elements=finite)


@given(vec3)
def test_mrp_to_dcm_matches_scipy(sigma):
    ref = Rotation.from_mrp(sigma).as_matrix().T  # passive DCM
    np.testing.assert_allclose(f.mrp_to_dcm(sigma), ref, atol=1e-12)


@given(vec3)
def test_dcm_to_mrp_round_trip_short_set(sigma):
    back = f.dcm_to_mrp(f.mrp_to_dcm(sigma))
    assert np.linalg.norm(back) <= 1 + 1e-12
    short = sigma if sigma @ sigma <= 1 else -sigma / (sigma @ sigma)
    if abs(np.linalg.norm(short) - 1) > 1e-6:  # |sigma| = 1 (180 deg) has two short sets
        np.testing.assert_allclose(back, short, atol=1e-9)
    np.testing.assert_allclose(f.mrp_to_dcm(back), f.mrp_to_dcm(sigma), atol=1e-12)


def test_dcm_to_mrp_matches_scipy_on_random_rotations():
    R = Rotation.random(500, random_state=1)
    C = np.transpose(R.as_matrix(), (0, 2, 1))
    sig = f.dcm_to_mrp(C)  # batched (N,3,3) -> (N,3)
    ref = R.as_mrp()  # scipy returns the short set too
    np.testing.assert_allclose(sig, ref, atol=1e-10)


def test_mrp_to_dcm_is_vectorised():
    s = np.random.default_rng(0).normal(size=(7, 3)) * 0.5
    C = f.mrp_to_dcm(s)
    assert C.shape == (7, 3, 3)
    for k in range(7):
        np.testing.assert_array_equal(C[k], f.mrp_to_dcm(s[k]))


@given(vec3, vec3)
def test_composition_convention(s1, s2):
    # C(compose(s1, s2)) = C(s2) C(s1): s1 first, then s2 (DESIGN.md section 3).
    s = f.mrp_compose(s1, s2)
    np.testing.assert_allclose(f.mrp_to_dcm(s), f.mrp_to_dcm(s2) @ f.mrp_to_dcm(s1), atol=1e-9)
    assert np.linalg.norm(s) <= 1 + 1e-12
    # scipy, active rotations: C(s2) C(s1) = (R1 R2)^T, i.e. the active rotation R1 * R2.
    ref = (Rotation.from_mrp(s1) * Rotation.from_mrp(s2)).as_matrix().T
    np.testing.assert_allclose(f.mrp_to_dcm(s), ref, atol=1e-9)


def test_composition_is_not_vector_addition():
    # The trap of paper 000 eq 15: adding MRP increments is wrong for finite rotations.
    s1, s2 = np.array([0.2, 0.0, 0.0]), np.array([0.0, 0.2, 0.0])
    composed = f.mrp_compose(s1, s2)
    assert np.linalg.norm(composed - (s1 + s2)) > 1e-3


def test_shadow_set():
    s = np.array([0.3, -0.4, 0.5])
    sh = f.mrp_shadow(s)
    np.testing.assert_allclose(sh, -s / (s @ s))
    np.testing.assert_allclose(f.mrp_to_dcm(sh), f.mrp_to_dcm(s), atol=1e-12)
    np.testing.assert_allclose(f.mrp_short(sh), s, atol=1e-12)
    with pytest.raises(ValueError, match="degenerate"):
        f.mrp_shadow([0.0, 0.0, 0.0])


@given(vec3, arrays(np.float64, 3, elements=st.floats(-1, 1)))
def test_mrp_kinematics_against_finite_difference(sigma, omega):
    # d(sigma)/dt = 1/4 B(sigma) omega, checked by rotating the passive DCM with body rate omega:
    # C(t + h) = exp(-[omega x] h) C(t).
    sigma = f.mrp_short(sigma)
    h = 1e-7
    C1 = Rotation.from_rotvec(omega * h).as_matrix().T @ f.mrp_to_dcm(sigma)
    s1 = f.dcm_to_mrp(C1)
    if np.linalg.norm(s1 - sigma) > 0.5:  # crossed the shadow switch within h: skip
        return
    np.testing.assert_allclose((s1 - sigma) / h, f.mrp_rate(sigma, omega), atol=2e-6)
    B = f.mrp_bmat(sigma)
    s2 = sigma @ sigma
    ref = (1 - s2) * np.eye(3) + 2 * np.array([[0, -sigma[2], sigma[1]], [sigma[2], 0, -sigma[0]],
                                               [-sigma[1], sigma[0], 0]]) + 2 * np.outer(sigma, sigma)
    np.testing.assert_allclose(B, ref, atol=1e-14)


@given(vec3)
def test_quaternion_conversions_match_scipy(sigma):
    q = f.mrp_to_quat(sigma)
    # scipy uses scalar-last active quaternions; the passive DCM's quaternion has the same vector
    # part for the same rotation (Schaub's Euler parameters), up to sign.
    ref = Rotation.from_mrp(sigma).as_quat()  # x, y, z, w
    ref = np.r_[ref[3], ref[:3]]
    assert min(np.linalg.norm(q - ref), np.linalg.norm(q + ref)) < 1e-10
    np.testing.assert_allclose(f.quat_to_dcm(q), f.mrp_to_dcm(sigma), atol=1e-12)
    np.testing.assert_allclose(f.mrp_to_dcm(f.quat_to_mrp(q)), f.mrp_to_dcm(sigma), atol=1e-12)
    q2 = f.dcm_to_quat(f.mrp_to_dcm(sigma))
    assert q2[0] >= 0 and min(np.linalg.norm(q2 - q), np.linalg.norm(q2 + q)) < 1e-10


def test_principal_angle():
    R = Rotation.random(50, random_state=2)
    for r in R:
        angle = np.linalg.norm(r.as_rotvec())
        assert f.mrp_principal_angle(r.as_mrp()) == pytest.approx(angle, abs=1e-12)


@given(st.floats(-1.5, 1.5), st.floats(-3.1, 3.1), st.floats(-3.1, 3.1))
def test_krylov_dcm_is_321_sequence(theta, psi, phi):
    # Paper 001's matrix is the passive 3-2-1 sequence: yaw psi (z), pitch theta (y), roll phi (x).
    ref = Rotation.from_euler("ZYX", [psi, theta, phi]).as_matrix().T
    A = f.krylov_to_dcm(theta, psi, phi)
    np.testing.assert_allclose(A, ref, atol=1e-12)
    ang = f.dcm_to_krylov(A)
    np.testing.assert_allclose(f.krylov_to_dcm(*ang), A, atol=1e-9)


def test_prng_deterministic_and_matches_reference():
    a, b = f.Prng(0), f.Prng(0)
    first = [a.next() for _ in range(3)]
    assert first == [b.next() for _ in range(3)]
    assert first == [0x99EC5F36CB75F2B4, 0xBF6E1F784956452A, 0x1A5F849D4933E6E0]
    assert f.Prng(1).next() != first[0]


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: f.mrp_to_dcm([1.0, 2.0]), r"shape \(3,\) or \(N, 3\)"),
        (lambda: f.mrp_to_dcm(np.zeros((2, 4))), r"shape"),
        (lambda: f.mrp_to_dcm([np.nan, 0, 0]), "non_finite"),
        (lambda: f.dcm_to_mrp(np.ones((3, 3))), "rotation matrix"),
        (lambda: f.dcm_to_mrp(np.diag([1.0, 1.0, -1.0])), "rotation matrix"),
        (lambda: f.mrp_compose([0, 0], [0, 0, 0]), "s1 must have shape"),
        (lambda: f.quat_to_dcm([0, 0, 0, 0]), "non-zero"),
    ],
)
def test_bad_inputs_raise_clear_errors(call, match):
    with pytest.raises(ValueError, match=match):
        call()
