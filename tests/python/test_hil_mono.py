"""The pipeline's MONO_POSE mode over the packet link (issue 9; docs/hil.md, docs/packets.md):

* in process, the pipeline's MONO_ESTIMATEs equal ``stereonav.flight.estimate_separation`` (the
  separation campaign's flight path, the dynamics prior chained frame to frame) bit for bit;
* the host fsw over a pipe gives bit-identical telemetry (CYCLES aside), the aarch64 fsw under
  qemu agrees within the documented tolerance;
* stereo FRAMEs in mono mode and MONO_FRAMEs in stereo mode are answered by MODE_MISMATCH, and a
  refused MONO_CONFIGURE leaves the running configuration in place;
* ``stereonav hil --scenario cubesat-separation`` writes its files.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

import stereonav.flight as fl
from stereonav.hil import TC_APID, TcEncoder, decode_stream, select
from stereonav.hil import packets as P
from stereonav.hil.packets import deterministic_packets
from stereonav.hil.mono import estimate_separation_reference, load_mono_scenario, mono_telecommands
from stereonav.hil.targets import TargetUnavailable, find_fsw, fsw_command, run_inproc, run_pipe

FRAMES = 5  # the first frame is a full-box search, the rest use the dynamics prior
# aarch64 vs host (docs/hil.md): FMA contraction changes the last bits of the DE's costs, which
# may steer the DE differently; the Levenberg-Marquardt polish lands both on the same minimum.
MONO_AARCH64_ANGLE_TOL_RAD = 1e-6
MONO_AARCH64_POS_TOL_M = 1e-6


@pytest.fixture(scope="module")
def scenario():
    return load_mono_scenario("cubesat-separation", FRAMES)


@pytest.fixture(scope="module")
def stream(scenario):
    return mono_telecommands(scenario)


@pytest.fixture(scope="module")
def inproc(stream):
    tms, errors = decode_stream(run_inproc(stream[0]))
    assert not errors
    return tms


def test_tables_include_the_mono_packets():
    c = fl.packet_constants()
    assert c["tc_apid"] == P.TC_APID and c["tm_apid"] == P.TM_APID and c["events"] == P.EVENTS
    assert c["format_version"] == 3
    m = np.zeros((8, 3))
    cfg = P.MonoConfig(1000.0, 1.0, 2.0, m)
    assert len(cfg.payload()) == c["payload_bytes"]["MONO_CONFIGURE_HEADER"] + 8 * c["payload_bytes"]["MONO_MARKER"]
    assert len(P.mono_frame_payload(0, 0.0, np.zeros((8, 2)))) == \
        c["payload_bytes"]["MONO_FRAME_HEADER"] + 8 * c["payload_bytes"]["MONO_ROW"]


def test_inproc_pipeline_equals_estimate_separation(scenario, inproc):
    assert [t.name for t in inproc] == ["EVENT"] * 3 + ["MONO_ESTIMATE"] * FRAMES + ["HOUSEKEEPING", "CYCLES"]
    assert [t.fields["event"] for t in select(inproc, "EVENT")] == ["BOOT", "MODE_CHANGED", "CONFIGURED"]
    ref = estimate_separation_reference(scenario)
    est = select(inproc, "MONO_ESTIMATE")
    assert sum(t.fields["status"] == 0 for t in est) >= FRAMES - 1
    for k, t in enumerate(est):
        e = t.fields
        assert e["frame_id"] == k and e["mode"] == 3
        assert e["status"] == ref["status"][k]
        assert e["generations"] == ref["generations"][k] and e["evaluations"] == ref["evaluations"][k]
        assert e["used_prior"] == bool(ref["used_prior"][k])
        assert e["next_prior_rad"] == ref["next_prior_rad"][k].tolist()  # exact: the same chain
        if e["status"] != 0:
            continue
        assert e["krylov_rad"] == ref["krylov_rad"][k].tolist()
        assert e["dcm_TC"] == ref["dcm_TC"][k].tolist()
        assert e["r_TC_C"] == ref["r_TC_C"][k].tolist()
        assert e["r_TC_C_eq6"] == ref["r_TC_C_eq6"][k].tolist()
        assert e["r_TC_C_ls"] == ref["r_TC_C_ls"][k].tolist()
        assert e["cost_px"] == ref["cost_px"][k]
    assert not est[0].fields["used_prior"] and all(t.fields["used_prior"] for t in est[1:] if t.fields["status"] == 0)
    # and against the truth: the separation starts at 0.5 m, where the pose is sharp
    d = np.asarray(est[1].fields["dcm_TC"]) @ scenario.dcm_true[1].T
    assert np.degrees(np.arccos(np.clip((np.trace(d) - 1) / 2, -1, 1))) < 1.0
    assert np.linalg.norm(np.asarray(est[1].fields["r_TC_C"]) - scenario.r_true[1]) < 0.01


def test_host_pipe_is_bit_identical(stream, inproc):
    try:
        cmd = fsw_command("host", find_fsw("host"))
    except TargetUnavailable as exc:
        pytest.skip(str(exc))
    out, code = run_pipe(cmd, stream[0], timeout_s=120)
    assert code == 0
    tms, errors = decode_stream(out)
    assert not errors
    assert deterministic_packets(tms) == deterministic_packets(inproc)


def test_aarch64_fsw_agrees_within_tolerance(stream, inproc):
    try:
        cmd = fsw_command("aarch64", find_fsw("aarch64"))
    except TargetUnavailable as exc:
        pytest.skip(f"aarch64 build absent ({exc}); `make test` builds it before the Python tests")
    out, code = run_pipe(cmd, stream[0], timeout_s=300)
    assert code == 0
    a64, errors = decode_stream(out)
    assert not errors
    ea, er = select(a64, "MONO_ESTIMATE"), select(inproc, "MONO_ESTIMATE")
    assert len(ea) == len(er) == FRAMES
    for x, y in zip(ea, er):
        assert x.fields["status"] == y.fields["status"] and x.fields["frame_id"] == y.fields["frame_id"]
        if y.fields["status"] != 0:
            continue
        da = np.asarray(x.fields["dcm_TC"]) @ np.asarray(y.fields["dcm_TC"]).T
        assert np.arccos(np.clip((np.trace(da) - 1) / 2, -1, 1)) <= MONO_AARCH64_ANGLE_TOL_RAD
        assert np.linalg.norm(np.subtract(x.fields["r_TC_C"], y.fields["r_TC_C"])) <= MONO_AARCH64_POS_TOL_M
    assert [t.raw for t in select(a64, "EVENT")] == [t.raw for t in select(inproc, "EVENT")]


def test_mode_mismatch_and_refused_configuration_keep_the_state(scenario, inproc):
    enc = TcEncoder()
    bad = P.MonoConfig(**{**scenario.config.__dict__, "focal_px": -1.0})
    parts = [enc.set_mode("MONO_POSE"), enc.mono_configure(scenario.config),
             enc.frame(0, 0.0, np.zeros((0, 8))),                            # MODE_MISMATCH
             enc.mono_configure(bad),                                        # CONFIG_REJECTED (camera)
             enc.framed(TC_APID["MONO_FRAME"], P.mono_frame_payload(0, 0.0, scenario.uv[0, :3])),  # FRAME_REJECTED
             enc.mono_frame(0, float(scenario.t_s[0]), scenario.uv[0], scenario.visible[0]),       # == inproc frame 0
             enc.set_mode("STEREO_MOTION"),
             enc.mono_frame(1, 0.1, scenario.uv[1], scenario.visible[1])]     # MODE_MISMATCH
    tms, errors = decode_stream(run_inproc(b"".join(parts)))
    assert not errors
    ev = [t.fields for t in select(tms, "EVENT")]
    assert [e["event"] for e in ev] == ["BOOT", "MODE_CHANGED", "CONFIGURED", "MODE_MISMATCH", "CONFIG_REJECTED",
                                        "FRAME_REJECTED", "MODE_CHANGED", "MODE_MISMATCH"]
    assert ev[3]["detail"] == 3 and ev[4]["detail"] == 1 and ev[5]["detail"] == 3 and ev[7]["detail"] == 1
    est = select(tms, "MONO_ESTIMATE")
    assert len(est) == 1 and est[0].raw == select(inproc, "MONO_ESTIMATE")[0].raw


def test_cli_runs_the_separation(tmp_path):
    from stereonav.cli import main

    out = tmp_path / "hil"
    assert main(["hil", "--scenario", "cubesat-separation", "--frames", "3", "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["mode"] == "MONO_POSE" and s["estimates"] == 3 and s["decode_errors"] == 0
    assert s["rot_err_deg"]["n"] >= 2 and s["rot_err_deg"]["median"] < 1.0
    assert (out / "estimates.csv").read_text().count("\n") == 4
