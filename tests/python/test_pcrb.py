"""The posterior Cramér-Rao bound of the formation filter (stereonav.pcrb) against independent
computations: a plain Kalman covariance recursion with Phi and Q from scipy's matrix exponential
(Van Loan), finite differences of the projection, and the prior-only propagation at 36.7 km."""
import numpy as np
import pytest
from scipy.linalg import expm

from stereonav import pcrb
from stereonav.sim.camera import StereoRig
from stereonav.sim.scenario import load_preset

MU = 3.986004418e14


def _van_loan(rc, dt, q):
    """Phi and Q of rho'' = G rho + w (PSD q) by the 12x12 exponential (Van Loan 1978)."""
    r = np.linalg.norm(rc)
    G = -MU / r**3 * (np.eye(3) - 3.0 * np.outer(rc, rc) / r**2)
    A = np.zeros((6, 6))
    A[:3, 3:] = np.eye(3)
    A[3:, :3] = G
    Bq = np.zeros((6, 6))
    Bq[3:, 3:] = q * np.eye(3)
    M = np.zeros((12, 12))
    M[:6, :6] = -A
    M[:6, 6:] = Bq
    M[6:, 6:] = A.T
    E = expm(M * dt)
    Phi = E[6:, 6:].T
    return Phi, Phi @ E[:6, 6:]


def _kalman_covariance(P0, rc_mid, dt, q, H, Sigma):
    """Covariance form of the linear Kalman filter, Joseph update, frame 0 measured."""
    def upd(P, Hk):
        S = Hk @ P @ Hk.T + Sigma
        K = P @ Hk.T @ np.linalg.inv(S)
        I = np.eye(6) - K @ Hk
        return I @ P @ I.T + K @ Sigma @ K.T
    P = upd(P0, H[0])
    out = [P]
    for k in range(len(dt)):
        Phi, Q = _van_loan(rc_mid[k], dt[k], q)
        P = upd(Phi @ P @ Phi.T + Q, H[k + 1])
        out.append(P)
    return np.array(out)


def _setup(name, duration):
    p = load_preset(name, {"scenario.duration_s": duration})
    truth, rc_mid = pcrb._truth_and_chief(p)
    rig = StereoRig.from_preset(p["camera"])
    H = np.array([pcrb.pixel_jacobian(r, truth.dcm_CN, rig.focal_px, rig.baseline_m) for r in truth.r_TC_C])
    return p, truth, rc_mid, H


@pytest.mark.parametrize("name", ["formation-flying", "formation-flying-close"])
@pytest.mark.parametrize("qscale", [1.0, 0.0])
def test_pcrb_equals_an_independent_kalman_covariance_recursion(name, qscale):
    p, truth, rc_mid, H = _setup(name, 60.0)
    b = pcrb.formation_pcrb(p, q=None if qscale else 0.0)
    Sigma = np.diag([0.25, 0.25, 0.25])
    P0 = np.diag([49.0] * 3 + [0.04] * 3)
    ref = _kalman_covariance(P0, rc_mid, np.diff(truth.t), b["q"], H, Sigma)
    for k in (0, 1, 10, 30, 60):
        d = np.sqrt(np.diag(ref[k]))
        rel = np.abs(b["P"][k] - ref[k]) / np.outer(d, d)  # relative to the standard deviations
        assert rel.max() < 1e-6, (k, rel.max())


def test_tichavsky_form_equals_the_information_form():
    """Eq 21 of Tichavsky et al. as printed, with a q large enough for Q^-1, against the default form
    and the plain Kalman covariance recursion (Van Loan by scipy)."""
    p, truth, rc_mid, H = _setup("formation-flying-close", 40.0)
    q = 1e-8
    Phi, Q = pcrb.discrete_models(rc_mid, np.diff(truth.t), q)
    Sigma = np.diag([0.25, 0.25, 0.25])
    P0 = np.diag([49.0] * 3 + [0.04] * 3)
    a = pcrb.pcrb_recursion(P0, Phi, Q, H, Sigma, form="tichavsky")
    b = pcrb.pcrb_recursion(P0, Phi, Q, H, Sigma)
    ref = _kalman_covariance(P0, rc_mid, np.diff(truth.t), q, H, Sigma)
    d = np.sqrt(np.einsum("kii->ki", ref))
    scale = d[:, :, None] * d[:, None, :]
    assert np.max(np.abs(a - ref) / scale) < 1e-5
    assert np.max(np.abs(b - ref) / scale) < 1e-6
    with pytest.raises(ValueError):
        pcrb.pcrb_recursion(P0, Phi, Q, H, Sigma, form="other")


def test_pixel_jacobian_matches_finite_differences():
    rng = np.random.default_rng(3)
    A = np.linalg.qr(rng.standard_normal((3, 3)))[0]
    A *= np.sign(np.linalg.det(A))
    f, B = 16891.9, 1.0
    rho = A.T @ np.array([120.0, 7.0, -4.0])

    def pix(rho_N):
        x, y, z = A @ rho_N
        return np.array([f * y / x, f * z / x, f * (y - B) / x])

    J = pcrb.pixel_jacobian(A @ rho, A, f, B)
    num = np.array([(pix(rho + h) - pix(rho - h)) / 2e-4 for h in 1e-4 * np.eye(3)]).T
    np.testing.assert_allclose(J[:, :3], num, rtol=1e-7, atol=1e-9)
    assert np.all(J[:, 3:] == 0.0)


def test_at_the_papers_range_the_depth_bound_is_the_prior_carried_by_the_dynamics():
    # 36.7 km: the pixels add nearly nothing on depth, so the bound's depth sigma at 50 s is within a
    # few per cent of the prior propagated alone (7 m, 0.2 m/s -> ~12 m), far above the 1 m goal.
    p, truth, rc_mid, H = _setup("formation-flying", 50.0)
    b = pcrb.formation_pcrb(p, q=0.0)
    P = np.diag([49.0] * 3 + [0.04] * 3)
    for k, h in enumerate(np.diff(truth.t)):
        Phi, _ = _van_loan(rc_mid[k], h, 0.0)
        P = Phi @ P @ Phi.T
    depth_prior = np.sqrt((truth.dcm_CN @ P[:3, :3] @ truth.dcm_CN.T)[0, 0])
    assert 0.9 * depth_prior < b["depth_m"][-1] <= depth_prior * (1 + 1e-9)
    assert b["pos_m"][-1] > 10.0
    assert b["lateral_m"][-1] < 1.0  # the bearings do pin the lateral position


def test_ideal_filter_scores_the_nees_goal_like_a_consistent_filter():
    # The linear Kalman filter of the bound's own model is consistent by construction: over a few seeds
    # its average NEES is in band at most steps (fractions in [0, 1], mean well above one half).
    p = load_preset("formation-flying-close", {"scenario.duration_s": 40.0})
    fr = pcrb.ideal_nees_fractions(p, seeds=4, trials=50)
    assert fr.shape == (4,) and np.all((fr >= 0.0) & (fr <= 1.0))
    assert fr.mean() > 0.6


@pytest.mark.parametrize("name", ["formation-flying", "formation-flying-close"])
def test_ungated_flight_filter_equals_the_ideal_filter_on_the_campaign_draws(name):
    # docs/results.md 8.6: on the very initial errors and pixel noises of `stereonav run` (draws=
    # "campaign"), the flight filter without its gate has the NEES of the exact linear Kalman filter
    # (measured over 240 seeds: max difference 0.005 at 36.7 km; at 100 m the first frame's
    # nonlinearity, +0.03 at t = 0). A wrong draw reconstruction or a flight-filter inconsistency
    # would show up as O(1) differences.
    import stereonav.flight as fl
    from stereonav.montecarlo import formation
    from stereonav.montecarlo.seeds import sub_seeds, trial_seed
    from stereonav.sim.scenario import _chief_state, simulate_truth

    p = load_preset(name, {"scenario.duration_s": 60.0})
    trials, seed = 40, 3
    _, ideal = pcrb.ideal_nees_fractions(p, 1, trials, draws="campaign", first_seed=seed, return_nees=True)
    truth = simulate_truth(p, None)
    rig = StereoRig.from_preset(p["camera"])
    rc0, vc0 = _chief_state(p)
    dcm = truth.dcm_CN
    x_true = np.concatenate([truth.r_TC_C @ dcm, truth.v_TC_C @ dcm], axis=1)
    cfg = formation.filter_config(p, rig)
    cfg = fl.RelativeNavFilterConfig(fl.StereoCamera(rig.focal_px, rig.cx_px, rig.cy_px, rig.baseline_m),
                                     pixel_sigma_px=cfg.pixel_sigma_px, match_sigma_px=cfg.match_sigma_px,
                                     accel_psd=cfg.accel_psd, stereo_model=cfg.stereo_model, dynamics=cfg.dynamics,
                                     gate_bearing_chi2=1e30, gate_depth_chi2=1e30, gate_stereo_chi2=1e30)
    nees = []
    for i in range(trials):
        ss = sub_seeds(trial_seed(seed, i), formation.STREAMS)
        left, right = formation.pixel_measurements(rig, truth.r_TC_C, 0.5, 0.5, np.random.default_rng(ss["measurements"]))
        x0, P0 = formation._initial_state(p, x_true[0], np.random.default_rng(ss["filter"]))
        nees.append(formation.run_filter(cfg, x0, P0, rc0, vc0, dcm, truth.t, left, right, x_true)["nees"])
    d = np.abs(np.mean(nees, axis=0) - ideal[0])
    assert d.max() < (0.02 if name == "formation-flying" else 0.2), d.max()
    assert d[20:].max() < (0.02 if name == "formation-flying" else 0.1), d[20:].max()
