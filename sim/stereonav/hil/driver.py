"""``stereonav hil``: run a scenario through the flight pipeline on one target and write

* ``DIR/tc.bin``   the telecommand byte stream sent,
* ``DIR/tm.bin``   the raw telemetry byte stream received,
* ``DIR/telemetry.jsonl`` every decoded telemetry packet (one JSON object a line),
* ``DIR/estimates.csv``   the ESTIMATE packets, one row per frame pair, beside the truth,
* ``DIR/summary.json``    counts, statuses, errors against the truth, cycle counts, the digest
  of the ESTIMATE packets (equal digests = bit-identical estimates).
"""
from __future__ import annotations

import collections
import hashlib
import json
import time
from pathlib import Path

import numpy as np

from .packets import decode_stream, select
from .scenario import Scenario, load_scenario, telecommands
from .targets import find_fsw, fsw_command, run_inproc, run_pipe, run_pty

TARGETS = ("inproc", "host", "aarch64")
LINKS = ("pipe", "pty")


def run_target(target: str, tc: bytes, barrier_seq: int, *, link: str = "pipe", fsw=None,
               timeout_s: float = 300.0) -> tuple[bytes, dict]:
    """The telemetry bytes of ``tc`` on ``target`` and a description of how it ran."""
    if target not in TARGETS:
        raise ValueError(f"target must be one of {TARGETS}, got {target!r}")
    if link not in LINKS:
        raise ValueError(f"link must be one of {LINKS}, got {link!r}")
    t0 = time.perf_counter()
    if target == "inproc":
        tm, info = run_inproc(tc), {"command": "stereonav.flight.Pipeline", "link": "in-process", "exit_code": 0}
    else:
        cmd = fsw_command(target, find_fsw(target, fsw))
        if link == "pty":
            tm, code = run_pty(cmd, tc, barrier_seq, timeout_s=timeout_s)
        else:
            tm, code = run_pipe(cmd, tc, timeout_s=timeout_s)
        info = {"command": " ".join(Path(c).name if i == 0 else c for i, c in enumerate(cmd)), "link": link,
                "exit_code": code}
    info["wall_s"] = time.perf_counter() - t0
    return tm, info


def estimate_digest(tms) -> str:
    """SHA-256 over the ESTIMATE, MONO_ESTIMATE and FILTER_ESTIMATE packets (header to CRC), in order."""
    h = hashlib.sha256()
    for t in tms:
        if t.name in ("ESTIMATE", "MONO_ESTIMATE", "FILTER_ESTIMATE"):
            h.update(t.raw)
    return h.hexdigest()


def _errors(sc: Scenario, est: list) -> tuple[np.ndarray, np.ndarray]:
    from stereonav.montecarlo.trials import _rotation_error_deg

    by_id = {int(f): i for i, f in enumerate(sc.frame_id)}
    sig = np.full((len(est), 3), np.nan)
    rc = np.full((len(est), 3), np.nan)
    truth_s = np.full((len(est), 3), np.nan)
    truth_r = np.full((len(est), 3), np.nan)
    for j, t in enumerate(est):
        i = by_id.get(t.fields["frame_id"])
        if i is None:
            continue
        truth_s[j], truth_r[j] = sc.sigma_true[i], sc.r_c_true[i]
        if t.fields["status"] == 0:
            sig[j], rc[j] = t.fields["sigma"], t.fields["r_c"]
    return _rotation_error_deg(sig, truth_s), np.linalg.norm(rc - truth_r, axis=1)


def _stats(x: np.ndarray) -> dict:
    x = x[np.isfinite(x)]
    if x.size == 0:
        return {"n": 0}
    return {"n": int(x.size), "median": float(np.median(x)), "p95": float(np.percentile(x, 95)), "max": float(x.max())}


def common_summary(tms, errors, info: dict, target: str, scenario: str, mode: str, sent: int, estimates: int,
                   digest: str) -> dict:
    """The summary.json keys every scenario has: target and run, packet and event counts, decode
    errors, the estimate digest, the last CYCLES and HOUSEKEEPING."""
    cyc = select(tms, "CYCLES")
    hk = select(tms, "HOUSEKEEPING")
    return {
        "target": target, **info, "scenario": scenario, "mode": mode, "pairs_sent": sent,
        "packets": dict(collections.Counter(t.name for t in tms)),
        "events": dict(collections.Counter(t.fields["event"] for t in select(tms, "EVENT"))),
        "decode_errors": len(errors), "estimates": estimates, "estimates_sha256": digest,
        "cycles": cyc[-1].fields if cyc else None,
        "housekeeping": hk[-1].fields if hk else None,
    }


def summarise(sc: Scenario, tms, errors, info: dict, target: str, digest: str | None = None) -> dict:
    est = select(tms, "ESTIMATE")
    rot, rce = _errors(sc, est) if est else (np.array([]), np.array([]))
    return {
        **common_summary(tms, errors, info, target, sc.name, "STEREO_MOTION", len(sc.rows), len(est),
                         digest or estimate_digest(tms)),
        "estimate_status": dict(collections.Counter(str(t.fields["status"]) for t in est)),
        "tracker_status": dict(collections.Counter(str(t.fields["tracker_status"]) for t in est)),
        "rot_err_deg": _stats(rot), "rc_err_m": _stats(rce),
        "omega_TC_C_final": est[-1].fields["omega_TC_C"] if est else None,
    }


def write_common(out: Path, tc: bytes, tm: bytes, tms, summary: dict) -> None:
    """The files every scenario writes: tc.bin, tm.bin, telemetry.jsonl and summary.json."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "tc.bin").write_bytes(tc)
    (out / "tm.bin").write_bytes(tm)
    with open(out / "telemetry.jsonl", "w") as f:
        for t in tms:
            f.write(json.dumps({"apid": t.apid, "seq": t.seq, "name": t.name, **t.fields}) + "\n")
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")


def write_outputs(out: Path, tc: bytes, tm: bytes, tms, sc: Scenario, summary: dict) -> None:
    write_common(out, tc, tm, tms, summary)
    by_id = {int(f): i for i, f in enumerate(sc.frame_id)}
    with open(out / "estimates.csv", "w") as f:
        f.write("frame_id,t_s,range_m,status,tracker_status,num_inliers,iterations,sigma_x,sigma_y,sigma_z,"
                "r_c_x,r_c_y,r_c_z,true_sigma_x,true_sigma_y,true_sigma_z,true_r_c_x,true_r_c_y,true_r_c_z,"
                "omega_x,omega_y,omega_z,confidence\n")
        for t in select(tms, "ESTIMATE"):
            e = t.fields
            i = by_id.get(e["frame_id"])
            ts = sc.sigma_true[i] if i is not None else [np.nan] * 3
            tr = sc.r_c_true[i] if i is not None else [np.nan] * 3
            rg = sc.range_m[i] if i is not None else np.nan
            vals = [e["frame_id"], e["t_s"], rg, e["status"], e["tracker_status"], e["num_inliers"], e["iterations"],
                    *e["sigma"], *e["r_c"], *ts, *tr, *e["omega_TC_C"], e["confidence"]]
            f.write(",".join(repr(float(v)) if isinstance(v, (float, np.floating)) else str(v) for v in vals) + "\n")


PIPELINES = ("auto", "stereo", "mono", "filter")


def _pipeline_of(scenario: str, pipeline: str) -> str:
    """The pipeline mode a scenario runs in: as asked, or for "auto" from the preset's campaign kind."""
    from .filter import is_filter_preset
    from .mono import is_mono_preset

    if pipeline not in PIPELINES:
        raise ValueError(f"pipeline must be one of {PIPELINES}, got {pipeline!r}")
    if pipeline != "auto":
        return pipeline
    if is_mono_preset(scenario):
        return "mono"
    return "filter" if is_filter_preset(scenario) else "stereo"


def run_hil(target: str, scenario: str, frames: int, out: str | Path, *, link: str = "pipe", fsw=None,
            seed: int | None = None, method: str | None = None, hk_period_frames: int = 0,
            timeout_s: float = 300.0, pipeline: str = "auto") -> dict:
    """Run ``scenario`` (``frames`` frames) on ``target`` and write DIR's files (module docstring).
    ``pipeline``: "stereo" (STEREO_MOTION), "mono" (MONO_POSE; the separation campaign's presets,
    hil/mono.py), "filter" (FILTER; the formation campaign's presets, hil/filter.py) or "auto"
    (from the preset's campaign kind, else stereo)."""
    from . import filter as hf
    from . import mono as hm

    kind = _pipeline_of(scenario, pipeline)
    if kind != "stereo" and hk_period_frames:
        raise ValueError(f"--hk-period is not supported by the {kind} scenario (HOUSEKEEPING at the end only)")
    if kind == "mono":
        sc = hm.load_mono_scenario(scenario, frames, seed=seed, method=method)
        tc, barrier = hm.mono_telecommands(sc)
        summ, write = hm.summarise_mono, hm.write_mono_outputs
    elif kind == "filter":
        sc = hf.load_filter_scenario(scenario, frames, seed=seed)
        tc, barrier = hf.filter_telecommands(sc)
        summ, write = hf.summarise_filter, hf.write_filter_outputs
    else:
        sc = load_scenario(scenario, frames, seed=seed, method=method, hk_period_frames=hk_period_frames)
        tc, barrier = telecommands(sc)
        summ, write = summarise, write_outputs
    tm, info = run_target(target, tc, barrier, link=link, fsw=fsw, timeout_s=timeout_s)
    tms, errors = decode_stream(tm)
    summary = summ(sc, tms, errors, info, target, estimate_digest(tms))
    write(Path(out), tc, tm, tms, sc, summary)
    return summary
