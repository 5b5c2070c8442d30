"""The pipeline's FILTER mode over the packet link (issue 9; docs/hil.md, docs/packets.md):

* in process, the pipeline's FILTER_ESTIMATEs equal the direct ``stereonav.flight.RelativeNavFilter``
  binding driven by the formation campaign (``formation.run_filter``) on the same measurements,
  bit for bit (state, covariance, statuses, NIS);
* the host fsw over a pipe and over a pty gives bit-identical telemetry (CYCLES aside), the
  aarch64 fsw under qemu agrees within the documented tolerance;
* bad packets and commands of the new telecommands are answered by events and the last good
  estimate is kept; RESET restarts the filter from its configured initial state;
* ``stereonav hil --scenario formation-flying-close`` writes its files.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

import stereonav.flight as fl
from stereonav.hil import ASM, TC_APID, TcEncoder, decode_stream, select, space_packet
from stereonav.hil import packets as P
from stereonav.hil.packets import deterministic_packets
from stereonav.hil.filter import filter_telecommands, load_filter_scenario, run_filter_reference
from stereonav.hil.targets import run_inproc, run_pipe, run_pty

FRAMES = 30  # 30 s of the 100 m formation at 1 Hz
# aarch64 vs host: the tolerance of the stereo scenario (docs/hil.md, "aarch64 tolerance"): FMA
# contraction on aarch64 changes the last bits; per field of each FILTER_ESTIMATE,
# max |aarch64 - host| <= FILTER_AARCH64_NORM_RTOL * max |host|.
FILTER_AARCH64_NORM_RTOL = 1e-6


@pytest.fixture(scope="module")
def run():
    """The scenario, its telecommand stream and barrier, and its in-process telemetry."""
    sc = load_filter_scenario("formation-flying-close", FRAMES)
    tc, barrier = filter_telecommands(sc)
    tms, errors = decode_stream(run_inproc(tc))
    assert not errors
    return sc, (tc, barrier), tms


@pytest.fixture(scope="module")
def scenario(run):
    return run[0]


def test_tables_include_the_filter_packets(scenario):
    c = fl.packet_constants()
    assert c["tc_apid"] == P.TC_APID and c["tm_apid"] == P.TM_APID and c["events"] == P.EVENTS
    assert c["payload_bytes"]["FILTER_CONFIGURE"] == len(scenario.config.payload())
    assert c["payload_bytes"]["FILTER_FRAME"] == len(P.filter_frame_payload(0, 0.0, (1, 2), (3, 4)))


def test_inproc_pipeline_equals_the_direct_filter_binding(run):
    scenario, _, inproc = run
    assert [t.name for t in inproc] == ["EVENT"] * 3 + ["FILTER_ESTIMATE"] * FRAMES + ["HOUSEKEEPING", "CYCLES"]
    assert [t.fields["event"] for t in select(inproc, "EVENT")] == ["BOOT", "MODE_CHANGED", "CONFIGURED"]
    ref = run_filter_reference(scenario)
    est = select(inproc, "FILTER_ESTIMATE")
    for k, t in enumerate(est):
        e = t.fields
        assert e["frame_id"] == k and e["mode"] == 2
        assert e["bearing_status"] == ref["bearing_status"][k] and e["stereo_status"] == ref["stereo_status"][k]
        if k > 0:
            assert e["predict_status"] == ref["predict_status"][k] == 0
        assert e["x"] == ref["x"][k].tolist(), k  # exact: the same filter on the same numbers
        assert e["P"] == ref["P"][k].tolist(), k
        if ref["bearing_status"][k] == 0:
            assert e["nis_bearing"] == ref["nis_bearing"][k]
        if ref["stereo_status"][k] == 0:
            assert e["nis_stereo"] == ref["nis_stereo"][k] and e["stereo_dof"] == ref["stereo_dof"][k]
    # a 99.9 % gate may refuse one of the 60 innovations; no more
    assert sum(t.fields["bearing_status"] == 0 for t in est) + sum(t.fields["stereo_status"] == 0 for t in est) \
        >= 2 * FRAMES - 1
    # and against the truth: at 100 m the filter converges in 30 s
    err = np.linalg.norm(np.asarray(est[-1].fields["x"][:3]) - scenario.x_true_N[-1, :3])
    assert err < 2.0  # from a 7 m / 0.2 m/s start (the preset's); the 1 m is at 50 s
    assert err < 3 * np.sqrt(np.trace(np.asarray(est[-1].fields["P"])[:3, :3]))
    hk = select(inproc, "HOUSEKEEPING")[-1].fields
    assert hk["mode"] == 2 and hk["frames_received"] == FRAMES and hk["frames_ok"] >= FRAMES - 1


def test_inproc_host_pipe_and_pty_are_bit_identical(run, host_cmd):
    _, (tc, barrier), inproc = run
    pipe, code_pipe = run_pipe(host_cmd, tc, timeout_s=120)
    pty, code_pty = run_pty(host_cmd, tc, barrier, timeout_s=120)
    assert code_pipe == 0 and code_pty == 0
    for out in (pipe, pty):
        tms, errors = decode_stream(out)
        assert not errors
        assert deterministic_packets(tms) == deterministic_packets(inproc)
    cyc = select(decode_stream(pipe)[0], "CYCLES")[-1].fields
    assert cyc["clock_source"] == 1
    for name, s in cyc["stages"].items():
        assert s["count"] == FRAMES and 0 < s["min"] <= s["mean"] <= s["max"], name


def test_aarch64_fsw_agrees_within_tolerance(run, aarch64_cmd):
    _, (tc, _), inproc = run
    out, code = run_pipe(aarch64_cmd, tc, timeout_s=300)
    a64, errors = decode_stream(out)
    assert code == 0 and not errors
    ea, er = select(a64, "FILTER_ESTIMATE"), select(inproc, "FILTER_ESTIMATE")
    assert len(ea) == len(er) == FRAMES
    for x, y in zip(ea, er):
        for k in ("frame_id", "predict_status", "bearing_status", "stereo_status", "stereo_dof", "steps",
                  "bearing_accepted", "stereo_accepted"):
            assert x.fields[k] == y.fields[k], k
        for k in ("x", "P", "nis_bearing", "nis_stereo", "r_chief_N", "v_chief_N"):
            a, b = np.asarray(x.fields[k], float), np.asarray(y.fields[k], float)
            assert np.max(np.abs(a - b)) <= FILTER_AARCH64_NORM_RTOL * np.max(np.abs(b)), (k, x.fields["frame_id"])
    assert [t.raw for t in select(a64, "EVENT")] == [t.raw for t in select(inproc, "EVENT")]


def test_bad_packets_and_reset_keep_the_last_good_estimate(run, host_cmd):
    sc, _, inproc = run
    enc = TcEncoder()
    good = [P.filter_frame_payload(k, float(sc.t_s[k]), sc.left[k], sc.right[k]) for k in range(4)]
    bad_cfg = P.FilterConfig(**{**sc.config.__dict__, "P0": -np.eye(6)})
    parts = [enc.framed(TC_APID["FILTER_FRAME"], good[0]),      # MODE_MISMATCH (stereo mode)
             enc.set_mode("FILTER"),
             enc.framed(TC_APID["FILTER_FRAME"], good[0]),      # NOT_CONFIGURED
             enc.filter_configure(bad_cfg),                     # CONFIG_REJECTED, detail 3
             enc.filter_configure(sc.config),
             enc.framed(TC_APID["FILTER_FRAME"], good[0]), enc.framed(TC_APID["FILTER_FRAME"], good[1]),
             enc.framed(TC_APID["FILTER_FRAME"], good[1][:-1]),  # BAD_LENGTH
             enc.framed(TC_APID["FILTER_CONFIGURE"], sc.config.payload() + b"\x00")]  # BAD_LENGTH
    crc = bytearray(enc.framed(TC_APID["FILTER_FRAME"], good[2]))
    crc[30] ^= 0x01
    parts += [bytes(crc),                                        # BAD_CRC
              ASM + space_packet(0x016, 0, good[2]),             # UNKNOWN_APID
              enc.framed(TC_APID["FILTER_FRAME"], P.filter_frame_payload(2, float("nan"), sc.left[2], sc.right[2])),
              enc.framed(TC_APID["FILTER_FRAME"], good[2]), enc.framed(TC_APID["FILTER_FRAME"], good[3]),
              enc.reset(),                                       # RESET_DONE: from the initial state again
              enc.framed(TC_APID["FILTER_FRAME"], good[0])]
    barrier = enc.seq[TC_APID["REQUEST_HK"]]
    parts.append(enc.request_hk())
    body = b"".join(parts)
    tail = enc.framed(TC_APID["FILTER_FRAME"], good[3])[:25]     # TRUNCATED
    tc = body + tail
    out, code = run_pipe(host_cmd, tc, timeout_s=120)
    assert code == 0
    tms, errors = decode_stream(out)
    assert not errors
    events = [t.fields for t in select(tms, "EVENT")]
    assert [e["event"] for e in events] == ["BOOT", "MODE_MISMATCH", "MODE_CHANGED", "NOT_CONFIGURED",
                                            "CONFIG_REJECTED", "CONFIGURED", "BAD_LENGTH", "BAD_LENGTH", "BAD_CRC",
                                            "UNKNOWN_APID", "FRAME_REJECTED", "RESET_DONE", "TRUNCATED"]
    assert events[4]["detail"] == 3
    est = select(tms, "FILTER_ESTIMATE")
    ref = select(inproc, "FILTER_ESTIMATE")
    # frames 0..3 equal the clean run's (the bad packets changed nothing), then frame 0 again (the
    # payloads: the packet after RESET has the next telemetry sequence count)
    assert [t.raw[6:-2] for t in est] == [t.raw[6:-2] for t in ref[:4]] + [ref[0].raw[6:-2]]
    assert decode_stream(run_inproc(tc))[0] and deterministic_packets(decode_stream(run_inproc(tc))[0]) == deterministic_packets(tms)
    pty, code_pty = run_pty(host_cmd, body, barrier, timeout_s=120)
    assert code_pty == 0
    assert deterministic_packets(decode_stream(pty)[0]) == deterministic_packets(tms)[:-1]  # no end of file: no TRUNCATED


def test_cli_writes_the_filter_scenario(tmp_path):
    from stereonav.cli import main

    out = tmp_path / "hil"
    assert main(["hil", "--target", "inproc", "--scenario", "formation-flying-close", "--frames", "12",
                 "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["mode"] == "FILTER" and s["estimates"] == 12 and s["decode_errors"] == 0
    assert s["pos_err_m"]["n"] == 12 and s["pos_err_m_final"] < 5.0
    tms, errors = decode_stream((out / "tm.bin").read_bytes())
    assert not errors and len(select(tms, "FILTER_ESTIMATE")) == 12
    lines = (out / "estimates.csv").read_text().splitlines()
    assert len(lines) == 13 and lines[0].startswith("frame_id,t_s,range_m")
