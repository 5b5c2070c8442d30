"""The relative-navigation filter of paper 002 (stereonav.flight.RelativeNavFilter): binding, the
discretisation against scipy, agreement with filterpy to 1e-9, a small Monte Carlo's consistency and
accuracy, and the formation campaign kind end to end."""
import json

import numpy as np
import pytest

import stereonav.flight as fl
from stereonav.filter_reference import FilterpyRelativeNav, chief_rk4_step, van_loan
from stereonav.montecarlo import formation
from stereonav.sim import relative
from stereonav.sim.scenario import load_preset

MU = 3.986004418e14
CHIEF_R = np.array([1.2e7, -1.4e7, 7.0e6])
CHIEF_V = np.array([2500.0, 2800.0, 1400.0])


def _cam():
    return fl.StereoCamera(125e-3 / 7.4e-6, 1023.5, 1023.5, 1.0)


def _filter(model="decorrelated", q=1e-10):
    cfg = fl.RelativeNavFilterConfig(_cam(), pixel_sigma_px=0.5, match_sigma_px=0.5, accel_psd=q, stereo_model=model)
    f = fl.RelativeNavFilter(cfg)
    P0 = np.diag([49.0] * 3 + [0.04] * 3)
    assert f.initialise(np.array([100.0, 2, -1, 0.01, 0.02, -0.01]), P0, CHIEF_R, CHIEF_V, np.eye(3)) == fl.Status.OK
    return f


def test_binding_checks_config_input_and_statuses():
    with pytest.raises(ValueError, match="stereo_model"):
        fl.RelativeNavFilterConfig(_cam(), stereo_model="both")
    with pytest.raises(ValueError, match="RelativeNavFilterConfig"):
        fl.RelativeNavFilterConfig(_cam(), pixel_sigma_px=-1.0)
    f = _filter()
    x = f.x.copy()
    assert f.predict(0.0) == fl.Status.BAD_TIME
    assert f.predict(float("nan")) == fl.Status.BAD_TIME
    assert f.update_bearing(np.array([np.nan, 1.0])) == fl.Status.NON_FINITE
    assert f.update_bearing(np.array([1e6, 0.0])) == fl.Status.REJECTED  # far outside the 7 m prior
    assert f.counters["bearing_rejected"] == 1
    np.testing.assert_array_equal(f.x, x)
    with pytest.raises(ValueError, match="uv_left"):
        f.update_bearing(np.zeros(3))
    assert f.initialise(x, -np.eye(6), CHIEF_R, CHIEF_V, np.eye(3)) == fl.Status.NOT_POSITIVE_DEFINITE
    assert f.P.shape == (6, 6) and f.x.shape == (6,)


@pytest.mark.parametrize("rc, dt", [(CHIEF_R, 1.0), (np.array([4.0e6, 4.5e6, 2.5e6]), 10.0)])
def test_discrete_model_matches_scipy_van_loan(rc, dt):
    Phi, Q = fl.RelativeNavFilter.discrete_model(rc, MU, dt, 1e-10)
    Phi_r, Q_r = van_loan(rc, dt, 1e-10)
    np.testing.assert_allclose(Phi, Phi_r, rtol=0, atol=1e-12 * (1 + dt))
    np.testing.assert_allclose(Q, Q_r, rtol=0, atol=1e-10 * np.abs(Q_r).max())


def test_predict_follows_eq4_integrated_along_the_chief_orbit():
    """200 s of 1 s predictions against scipy's DOP853 integration of eq 4 along the same chief path."""
    f = _filter(q=0.0)
    x0 = f.x.copy()
    t = np.arange(201.0)
    rc, vc, path = CHIEF_R.copy(), CHIEF_V.copy(), [CHIEF_R.copy()]
    for _ in range(200):
        for _ in range(10):
            rc, vc = chief_rk4_step(rc, vc, 0.1)
        path.append(rc.copy())
        assert f.predict(1.0) == fl.Status.OK
    r_ref, v_ref = relative.inertial_linear_propagate(x0, np.array(path), t)
    assert np.linalg.norm(f.x[:3] - r_ref[-1]) < 1e-6 * np.linalg.norm(x0[:3])
    assert np.linalg.norm(f.x[3:] - v_ref[-1]) < 1e-8
    np.testing.assert_allclose(f.r_chief_N, path[-1], rtol=1e-10)


def _close_sequence(seed=3, frames=151):
    preset = load_preset("formation-flying-close", {"scenario.duration_s": float(frames - 1)})
    from stereonav.sim.camera import StereoRig
    from stereonav.sim.scenario import _chief_state, simulate_truth

    truth = simulate_truth(preset)
    rig = StereoRig.from_preset(preset["camera"])
    left, right = formation.pixel_measurements(rig, truth.r_TC_C, 0.5, 0.5, np.random.default_rng(seed))
    rc0, vc0 = _chief_state(preset)
    x_true = np.concatenate([truth.r_TC_C @ truth.dcm_CN, truth.v_TC_C @ truth.dcm_CN], axis=1)
    return preset, rig, truth, left, right, rc0, vc0, x_true


def test_flight_filter_equals_filterpy_to_1e9():
    """Same model (eq 4 by Van Loan in the reference), same measurements, every Kalman step by filterpy."""
    preset, rig, truth, left, right, rc0, vc0, x_true = _close_sequence()
    q = 1e-10
    x0 = x_true[0] + np.array([5.0, -4.0, 6.0, 0.1, -0.2, 0.15])
    P0 = np.diag([49.0] * 3 + [0.04] * 3)
    cfg = fl.RelativeNavFilterConfig(fl.StereoCamera(rig.focal_px, rig.cx_px, rig.cy_px, rig.baseline_m),
                                     pixel_sigma_px=0.5, match_sigma_px=0.5, accel_psd=q,
                                     gate_bearing_chi2=1e12, gate_depth_chi2=1e12, bearing_iterations=1)
    f = fl.RelativeNavFilter(cfg)
    assert f.initialise(x0, P0, rc0, vc0, truth.dcm_CN) == fl.Status.OK
    ref = FilterpyRelativeNav((rig.focal_px, rig.cx_px, rig.cy_px, rig.baseline_m), 0.5, 0.5, q, x0, P0, rc0, vc0,
                              truth.dcm_CN)
    worst_x = worst_P = 0.0
    for k in range(truth.t.size):
        if k:
            assert f.predict(1.0) == fl.Status.OK
            ref.predict(1.0)
        assert f.update_bearing(left[k]) == fl.Status.OK
        ref.update_bearing(left[k])
        assert f.update_stereo(left[k], right[k]) == fl.Status.OK and f.stereo_dof == 1
        ref.update_stereo(left[k], right[k])
        worst_x = max(worst_x, np.max(np.abs(f.x - ref.x) / (np.abs(ref.x) + 1e-3)))
        worst_P = max(worst_P, np.max(np.abs(f.P - ref.P)) / np.max(np.abs(ref.P)))
    assert worst_x < 1e-9, worst_x
    assert worst_P < 1e-9, worst_P


def test_small_monte_carlo_is_consistent_and_meets_the_position_goal_at_100m():
    """10 runs of the close formation (100 m): average NEES inside its 95 % band at >= 90 % of steps,
    position error < 1 m by 50 s."""
    preset = load_preset("formation-flying-close", {"scenario.duration_s": 100.0})
    nees, err50 = [], []
    for i in range(10):
        res = formation.trial(preset, 1000 + i)["arrays"]
        nees.append(res["nees"])
        err50.append(res["pos_err_m"][50])
    nees = np.array(nees)
    lo, hi = formation.chi2_interval(6, 10)
    avg = nees.mean(axis=0)
    assert np.mean((avg >= lo) & (avg <= hi)) >= 0.9
    assert np.sqrt(np.mean(np.square(err50))) < 1.0


def test_independent_stereo_model_is_overconfident():
    """The paper's model (stereo position independent of the bearing from the same pixels) double
    counts the lateral information: its NEES sits well above the decorrelated filter's, which is
    inside its chi-square band (measured on 20 trials x 100 s: 9.8 against 5.5; docs/results.md)."""
    def anees(model):
        p = load_preset("formation-flying-close", {"scenario.duration_s": 60.0, "filter.stereo_model": model})
        return np.mean([formation.trial(p, 2000 + i)["arrays"]["nees"][10:].mean() for i in range(6)])

    n_dec, n_ind = anees("decorrelated"), anees("independent")
    assert 4.0 < n_dec < 8.0
    assert n_ind > 1.4 * n_dec


def test_formation_campaign_end_to_end(tmp_path):
    from stereonav.cli import main

    out = tmp_path / "ff"
    rc = main(["run", "formation-flying", "--trials", "3", "--workers", "1", "--frames", "61", "--no-progress",
               "--out", str(out), "--set", "camera.variant=f80_b0p5"])
    assert rc == 0
    s = json.loads((out / "summary.json").read_text())
    for key in ("position_error_m_at_50s", "position_error_m_at_100s", "velocity_error_mps_at_100s",
                "nees_in_bounds_fraction"):
        assert key in s
    assert s["trials"]["ok"] == 3 and s["campaign"]["camera_variant"] == "f80_b0p5"
    assert s["position_error_m_at_100s"] is None  # the run is 60 s long
    # At 36.7 km the depth is unobservable: the error stays at the 7 m prior's level, the filter knows it.
    assert 1.0 < s["position_error_m_at_50s"] < 30.0
    assert s["filter_sigma"]["depth_m_at_50s"] > 5.0 > s["filter_sigma"]["lateral_m_at_50s"]
    assert s["information_limit"]["stereo_depth_sigma_per_frame_m"] > 1e5
    # The posterior Cramer-Rao bound of the same model: 1 m at 50 s is out of reach for any estimator.
    b = s["pcrb"]
    assert b["position_m_at_50s"] > 10.0 and b["position_m_at_50s_q0"] > 10.0
    assert b["position_below_1m_possible_at_50s"] is False
    assert b["max_position_over_range_after_50s"] < 0.01
    assert 0.0 < b["rms_over_bound_at_50s"] < 3.0  # 3 trials: one draw of the unobserved depth
    assert s["campaign"]["dynamics"] == "two_body_j2" and s["campaign"]["stereo_model"] == "disparity"
    for name in ("report.html", "errors_position.png", "errors_velocity.png", "nees_nis.png", "pcrb.png"):
        assert (out / name).stat().st_size > 1000


def test_config_names_of_the_added_models():
    c = fl.RelativeNavFilterConfig(_cam(), stereo_model="disparity", dynamics="two_body_j2")
    assert c.stereo_model == "disparity" and c.dynamics == "two_body_j2"
    assert fl.RelativeNavFilterConfig(_cam()).dynamics == "eq4"  # the first version's default
    with pytest.raises(ValueError, match="dynamics"):
        fl.RelativeNavFilterConfig(_cam(), dynamics="kepler")
    with pytest.raises(ValueError):
        fl.RelativeNavFilterConfig(_cam(), dynamics="two_body_j2", j2=-1.0)
