"""The HIL driver and the packet link (issue 9; docs/hil.md, docs/packets.md).

* the CRC of the flight code, of spacepackets' CRC library and of Python's binascii agree;
* the Python tables of the format equal the flight code's (``stereonav.flight.packet_constants``);
* the in-process pipeline gives exactly the estimates of ``stereonav.flight.track_sequence``
  (the Monte Carlo's flight path) on the debris scenario;
* in process, the host fsw over a pipe and over a pty give bit-identical telemetry (everything
  but the CYCLES packets, whose counts are timings), and the aarch64 fsw under qemu agrees
  within the documented tolerance;
* bad packets (wrong length, bad CRC, unknown APID, truncated stream, garbage between packets)
  are each answered by an event, and the fsw keeps running and answering.
"""
from __future__ import annotations

import binascii
import json
import subprocess

import numpy as np
import pytest

import stereonav.flight as fl
from stereonav.hil import (ASM, EVENTS, TC_APID, TM_APID, TcEncoder, decode_stream, load_scenario, select,
                           space_packet, telecommands)
from stereonav.hil import packets as P
from stereonav.hil.packets import deterministic_packets
from stereonav.hil.targets import TargetUnavailable, find_fsw, fsw_command, run_inproc, run_pipe, run_pty

FRAMES = 25
# aarch64 vs host (docs/hil.md): both in doubles, but GCC contracts a*b+c into fused multiply-adds
# on aarch64 (-ffp-contract=fast, its default for C++) and cannot on baseline x86-64; the
# rounding differences (measured up to 1e-7 of a field's magnitude on the 24 pairs) are
# amplified by the ill-conditioned long-range geometry. Tolerance, per field of each ESTIMATE:
# max |aarch64 - host| <= AARCH64_NORM_RTOL * max |host| (a norm-wise relative error).
AARCH64_NORM_RTOL = 1e-6


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("debris-approach", FRAMES)


@pytest.fixture(scope="module")
def stream(scenario):
    return telecommands(scenario)


def test_crc_agrees_with_binascii_and_spacepackets_crc():
    rng = np.random.default_rng(4)
    for n in (0, 1, 9, 64, 1000):
        d = rng.integers(0, 256, n, dtype=np.uint8).tobytes()
        ref = binascii.crc_hqx(d, 0xFFFF)  # CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF
        assert fl.crc16_ccitt(d) == ref
        assert P.crc16_ccitt(d) == ref
    assert fl.crc16_ccitt(b"123456789") == 0x29B1


def test_python_tables_match_the_flight_code():
    c = fl.packet_constants()
    assert c["asm"] == ASM
    assert c["tc_apid"] == TC_APID
    assert c["tm_apid"] == TM_APID
    assert c["events"] == EVENTS
    assert c["max_packet_bytes"] == P.MAX_PACKET_BYTES
    assert c["payload_bytes"]["CONFIGURE"] == len(P.FswConfig(1.0, 0.0, 0.0, 0.1).payload())
    assert c["payload_bytes"]["FRAME_HEADER"] == len(P.frame_payload(0, 0.0, np.zeros((0, 8))))


def test_spacepackets_header_layout():
    pkt = space_packet(0x020, 5, b"\x01\x02")
    assert pkt[:6] == bytes([0x10, 0x20, 0xC0, 0x05, 0x00, 0x03])  # TC, apid 0x020, unsegmented, seq 5, len 4-1
    assert int.from_bytes(pkt[-2:], "big") == binascii.crc_hqx(pkt[:-2], 0xFFFF)


def test_inproc_pipeline_equals_track_sequence(scenario, stream):
    """The packet path gives the Monte Carlo's flight path exactly (same C++ components)."""
    tms, errors = decode_stream(run_inproc(stream[0]))
    assert not errors
    est = select(tms, "ESTIMATE")
    assert len(est) == len(scenario.rows)
    c = scenario.config
    ecfg = fl.EstimatorConfig(method=c.method, sample_size=c.sample_size, max_iterations=c.max_iterations,
                              confidence=c.confidence, inlier_threshold_px=c.inlier_threshold_px,
                              pixel_sigma_px=c.pixel_sigma_px, de_population=c.de_population,
                              de_generations=c.de_generations, de_F=c.de_F, de_CR=c.de_CR, seed=c.seed,
                              min_inlier_ratio=c.min_inlier_ratio, max_points=c.max_points or 256)
    assert c.min_inlier_ratio == 0.75 and c.max_points == 80  # the debris preset's cost bounds travel in CONFIGURE
    tcfg = fl.TrackerConfig(dt_s=c.dt_s, key_frame_spacing=c.key_frame_spacing)
    p = scenario.padded
    ref = fl.track_sequence(fl.StereoCamera(c.focal_px, c.cx_px, c.cy_px, c.baseline_m), ecfg, tcfg, p["uvL_t"],
                            p["uvR_t"], p["uvL_t1"], p["uvR_t1"], p["count"], p["t"], tracker_prior=True)
    status = np.array([t.fields["status"] for t in est])
    np.testing.assert_array_equal(status, ref["status"])
    assert (status == 0).sum() >= len(est) - 2
    ok = status == 0
    np.testing.assert_array_equal(np.array([t.fields["sigma"] for t in est])[ok], ref["sigma"][ok])
    np.testing.assert_array_equal(np.array([t.fields["r_c"] for t in est])[ok], ref["r_c"][ok])
    np.testing.assert_array_equal(np.array([t.fields["omega_TC_C"] for t in est]), ref["omega_TC_C"])
    np.testing.assert_array_equal([t.fields["tracker_status"] for t in est], ref["tracker_status"])


def test_inproc_host_pipe_and_pty_are_bit_identical(stream, host_cmd, scenario):
    tc, barrier = stream
    runs = {"inproc": run_inproc(tc)}
    runs["pipe"], code_pipe = run_pipe(host_cmd, tc, timeout_s=120)
    runs["pty"], code_pty = run_pty(host_cmd, tc, barrier, timeout_s=120)
    assert code_pipe == 0 and code_pty == 0
    decoded = {k: decode_stream(v) for k, v in runs.items()}
    for k, (tms, errors) in decoded.items():
        assert not errors, k
        assert len(select(tms, "ESTIMATE")) == len(scenario.rows), k
        assert [t.name for t in tms] == ["EVENT", "EVENT"] + ["ESTIMATE"] * len(scenario.rows) + \
            ["HOUSEKEEPING", "CYCLES"], k
    ref = deterministic_packets(decoded["inproc"][0])
    assert deterministic_packets(decoded["pipe"][0]) == ref
    assert deterministic_packets(decoded["pty"][0]) == ref
    # The cycle counters are live on the host fsw: every stage counted once per frame, non-zero.
    cyc = select(decoded["pipe"][0], "CYCLES")[-1].fields
    assert cyc["clock_source"] == 1
    for name, s in cyc["stages"].items():
        assert s["count"] == len(scenario.rows), name
        assert 0 < s["min"] <= s["mean"] <= s["max"], name
    assert cyc["stages"]["frame"]["min"] >= cyc["stages"]["estimate"]["min"]


def test_aarch64_fsw_agrees_within_tolerance(stream, scenario):
    try:
        cmd = fsw_command("aarch64", find_fsw("aarch64"))
    except TargetUnavailable as exc:
        pytest.skip(f"aarch64 build absent ({exc}); `make test` builds it before the Python tests")
    tc, _ = stream
    out, code = run_pipe(cmd, tc, timeout_s=300)
    assert code == 0
    a64, errors = decode_stream(out)
    assert not errors
    ref, _ = decode_stream(run_inproc(tc))
    ea, er = select(a64, "ESTIMATE"), select(ref, "ESTIMATE")
    assert len(ea) == len(er) == len(scenario.rows)
    for x, y in zip(ea, er):
        for k in ("frame_id", "status", "tracker_status", "num_inliers", "iterations", "num_valid"):
            assert x.fields[k] == y.fields[k], k
        for k in ("sigma", "r_c", "covariance", "rms_residual_px", "omega_TC_C", "omega_cov", "sigma_acc",
                  "r_centroid_C", "v_centroid_C", "centroid_cov", "confidence"):
            a, b = np.asarray(x.fields[k], float), np.asarray(y.fields[k], float)
            assert np.max(np.abs(a - b)) <= AARCH64_NORM_RTOL * np.max(np.abs(b)), (k, x.fields["frame_id"])
    assert [t.raw for t in select(a64, "EVENT")] == [t.raw for t in select(ref, "EVENT")]
    cyc = select(a64, "CYCLES")[-1].fields
    assert all(s["count"] == len(scenario.rows) and s["max"] > 0 for s in cyc["stages"].values())


def _bad_stream(scenario):
    """Good and bad packets interleaved (the expected events in the test below)."""
    enc = TcEncoder()
    fr = [P.frame_payload(int(f), float(t), r) for f, t, r in zip(scenario.frame_id[:4], scenario.t_s[:4],
                                                                    scenario.rows[:4])]
    parts = [enc.configure(scenario.config), enc.framed(TC_APID["FRAME"], fr[0])]
    # wrong length: a SET_MODE with two payload bytes (CRC fine), and a length field past the maximum
    parts.append(enc.framed(TC_APID["SET_MODE"], b"\x01\x00"))
    parts.append(ASM + space_packet(TC_APID["RESET"], 0, b"")[:4] + b"\xff\xff" + b"\x00\x00")
    # bad CRC: a frame with one payload bit flipped
    bad = bytearray(enc.framed(TC_APID["FRAME"], fr[1]))
    bad[200] ^= 0x04
    parts.append(bytes(bad))
    # unknown APID, CRC valid
    parts.append(ASM + space_packet(0x321, 0, b"\x00\x01\x02"))
    # garbage between packets
    parts.append(b"this is not a packet \x1a\xcf")
    parts.append(enc.framed(TC_APID["FRAME"], fr[2]))
    # a mode that does not exist, then back to work
    parts.append(enc.set_mode(7))
    parts.append(enc.framed(TC_APID["FRAME"], fr[3]))
    barrier = enc.seq[TC_APID["REQUEST_HK"]]
    parts.append(enc.request_hk())
    body = b"".join(parts)
    # truncated stream: the first 30 bytes of a further frame, then end of input
    tail = enc.framed(TC_APID["FRAME"], fr[0])[:30]
    return body, tail, barrier


EXPECTED_EVENTS = ["BOOT", "CONFIGURED", "BAD_LENGTH", "BAD_LENGTH", "GARBAGE", "BAD_CRC", "UNKNOWN_APID",
                   "GARBAGE", "BAD_PARAMETER"]


def test_bad_packets_are_answered_by_events_and_the_fsw_keeps_running(scenario, host_cmd):
    body, tail, barrier = _bad_stream(scenario)
    tc = body + tail
    pipe, code = run_pipe(host_cmd, tc, timeout_s=120)
    assert code == 0  # ran to the end of its input, no crash
    tms, errors = decode_stream(pipe)
    assert not errors
    events = [t.fields["event"] for t in select(tms, "EVENT")]
    assert events == EXPECTED_EVENTS + ["TRUNCATED"]
    ev = {e: t.fields for e, t in zip(events, select(tms, "EVENT"))}
    assert ev["TRUNCATED"]["detail"] == 26  # bytes of the packet received before the end
    assert ev["UNKNOWN_APID"]["apid"] == 0x321
    assert ev["BAD_PARAMETER"]["detail"] == 7
    # Every good frame was estimated, also the ones after the bad packets.
    est = select(tms, "ESTIMATE")
    assert [t.fields["frame_id"] for t in est] == [int(f) for f in scenario.frame_id[[0, 2, 3]]]
    assert all(t.fields["status"] == 0 for t in est)
    hk = select(tms, "HOUSEKEEPING")[-1].fields
    assert hk["packets_rejected"] == 4 and hk["frames_received"] == 3 and hk["frames_ok"] == 3
    assert hk["bytes_discarded"] > 0
    # The same stream in process gives the same telemetry, bit for bit (cycles aside).
    inproc, _ = decode_stream(run_inproc(tc))
    assert deterministic_packets(inproc) == deterministic_packets(tms)
    # Over a pty (no end of file there, so no truncated tail): the fsw answers the barrier after
    # every bad packet.
    pty, code_pty = run_pty(host_cmd, body, barrier, timeout_s=120)
    assert code_pty == 0
    ptms, perr = decode_stream(pty)
    assert not perr
    assert [t.fields["event"] for t in select(ptms, "EVENT")] == EXPECTED_EVENTS
    assert deterministic_packets(ptms) == deterministic_packets(inproc)[:len(deterministic_packets(ptms))]


def test_fsw_command_line_errors(host_cmd, tmp_path):
    r = subprocess.run(host_cmd + ["--bogus"], capture_output=True, timeout=30)
    assert r.returncode == 2 and b"unknown argument" in r.stderr
    r = subprocess.run(host_cmd + ["--device", str(tmp_path / "missing")], capture_output=True, timeout=30)
    assert r.returncode == 1 and b"cannot open" in r.stderr
    r = subprocess.run(host_cmd, input=b"", capture_output=True, timeout=30)  # empty input: BOOT, then exit
    tms, _ = decode_stream(r.stdout)
    assert r.returncode == 0 and [t.fields["event"] for t in tms] == ["BOOT"]


def test_cli_writes_tm_bin_and_summary(tmp_path, host_cmd):
    from stereonav.cli import main

    out = tmp_path / "hil"
    assert main(["hil", "--target", "host", "--frames", "6", "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    tms, errors = decode_stream((out / "tm.bin").read_bytes())
    assert not errors
    lines = (out / "telemetry.jsonl").read_text().splitlines()
    assert len(lines) == len(tms) == sum(s["packets"].values())
    assert s["estimates"] == 5 and s["exit_code"] == 0 and s["decode_errors"] == 0
    assert (out / "estimates.csv").read_text().count("\n") == 1 + 5
    out2 = tmp_path / "hil2"
    assert main(["hil", "--target", "inproc", "--frames", "6", "--out", str(out2)]) == 0
    assert json.loads((out2 / "summary.json").read_text())["estimates_sha256"] == s["estimates_sha256"]
    assert main(["hil", "--target", "host", "--fsw", str(tmp_path / "nope"), "--frames", "3",
                 "--out", str(out2)]) == 2


def test_driver_rejects_bad_telemetry_and_keeps_decoding(stream):
    """The driver's own decoder: corrupted, foreign and truncated telemetry is reported in
    ``errors`` and skipped; every intact packet around it is still decoded."""
    good = run_inproc(stream[0])
    ref, _ = decode_stream(good)
    pk = [ASM + t.raw for t in ref]
    bad = bytearray(pk[2])
    bad[40] ^= 0x01  # one ESTIMATE with a flipped bit
    foreign = ASM + space_packet(0x100, 0, b"\x00" * 10)  # a TC-type packet in the telemetry
    mangled = b"".join([pk[0], b"noise", pk[1], bytes(bad), foreign, *pk[3:], pk[2][:40]])
    tms, errors = decode_stream(mangled)
    assert [t.raw for t in tms] == [t.raw for t in ref[:2]] + [t.raw for t in ref[3:]]
    reasons = " | ".join(r for _, r in errors)
    assert "bytes outside packets" in reasons and "bad CRC" in reasons and "header" in reasons
    assert "stream ends inside a packet" in reasons
