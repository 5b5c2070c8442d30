"""The flight motion tracker on the simulator's truth: sign and frame of omega, convergence,
key frames, and the tracker inside track_sequence (the flight measurement path)."""
import numpy as np
import pytest

import stereonav.flight as f
from stereonav.sim import camera, geometry, measurements, scenario
from stereonav.sim.mrp import mrp_to_dcm


def close_range_run(key_spacing, frames=400, seed=3):
    """The debris tumble held at ~10 m (the preset's attitude and rates, a short trajectory)."""
    p = scenario.load_preset("debris-approach", {"relative.r0_m": [10.0, 2.5, 0.6], "relative.v0_mps": [0.0, 0.0, 0.0],
                                                 "scenario.duration_s": (frames - 1) * 0.1})
    truth = scenario.simulate_truth(p, seed)
    rig = camera.StereoRig.from_preset(p["camera"])
    shape = geometry.shape_from_preset(p["target"])
    rng = np.random.default_rng(seed)
    lm, nm = shape.landmarks(60, rng)
    fp = measurements.frame_pairs(truth, shape, lm, nm, rig, pixel_noise_px=0.1, matching_noise_px=0.1,
                                  inlier_ratio=0.75, outlier_temporal_fraction=0.5, p_lost=0.02,
                                  key_spacing=key_spacing, rng=rng)
    cam = f.StereoCamera(rig.focal_px, rig.cx_px, rig.cy_px, rig.baseline_m)
    out = f.track_sequence(cam, f.EstimatorConfig(), f.TrackerConfig(dt_s=0.1, key_frame_spacing=key_spacing),
                           fp.uvL_t, fp.uvR_t, fp.uvL_t1, fp.uvR_t1, fp.count, truth.t[fp.k1])
    omega_C = np.einsum("kji,kj->ki", mrp_to_dcm(truth.sigma_TC[fp.k1]), truth.omega_TC_T[fp.k1])
    return out, omega_C, truth, fp


def test_rate_of_one_increment_is_the_true_rate_in_camera_axes():
    out, omega_C, _, fp = close_range_run(1, frames=60)
    ok = out["status"] == 0
    rates = np.array([f.MotionTracker.rate_from_increment(s, 0.1) for s in out["sigma"][ok]])
    # per-pair rate noise ~ bound/dt = 0.03 deg / 0.1 s: the mean over 59 pairs is the truth
    np.testing.assert_allclose(rates.mean(axis=0), omega_C[ok].mean(axis=0), atol=np.radians(0.15))


@pytest.mark.parametrize("key_spacing", [1, 5])
def test_tracker_converges_and_its_sigma_is_honest(key_spacing):
    out, omega_C, truth, fp = close_range_run(key_spacing)
    err = np.linalg.norm(out["omega_TC_C"] - omega_C, axis=1)
    late = slice(len(err) // 2, None)
    assert np.degrees(np.sqrt(np.mean(err[late] ** 2))) < 0.02  # deg/s, vs 5.66 deg/s of tumble
    # consistency: the error is within a few reported sigmas (the filter is not overconfident)
    assert np.mean(err[late] < 3 * out["omega_sigma"][late]) > 0.9
    # the centroid tracks the visible surface, within a target radius of the centre of mass
    cen = np.linalg.norm(out["centroid_C"] - truth.r_TC_C[fp.k1], axis=1)
    assert np.nanmedian(cen[late]) < 0.2
    assert np.mean(out["confidence"][late] > 0.5) > 0.8


def test_key_frames_reduce_the_per_increment_rate_error():
    """Paper 000 recommendation 3: a longer interval between compared frames (same noise, larger
    rotation) lowers the rate error of a single increment at close range."""
    e = {}
    for K in (1, 5):
        out, omega_C, _, _ = close_range_run(K, frames=200)
        ok = out["status"] == 0
        rates = np.array([f.MotionTracker.rate_from_increment(s, 0.1 * K) for s in out["sigma"][ok]])
        e[K] = np.sqrt(np.mean(np.sum((rates - omega_C[ok]) ** 2, axis=1)))
    assert e[5] < 0.5 * e[1]


def test_bad_tracker_config():
    with pytest.raises(ValueError, match="TrackerConfig"):
        f.TrackerConfig(key_frame_spacing=0)
    with pytest.raises(ValueError, match="TrackerConfig"):
        f.TrackerConfig(dt_s=-1.0)
    t = f.MotionTracker(f.TrackerConfig())
    assert t.predict_increment() is None
