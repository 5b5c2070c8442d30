"""Determinism across processes (issue 10; docs/robustness.md, "Determinism").

The same seeded scenario, simulated and run through the flight pipeline in two separate Python
processes, gives bit-identical telemetry and estimates; and both equal this process's run. That
the in-process pipeline equals the host stereonav-fsw (over a pipe and a pty) bit for bit is
``test_hil.py::test_inproc_host_pipe_and_pty_are_bit_identical``; this file adds the
process-to-process half: no hidden state (global PRNG, uninitialised memory, address-dependent
ordering) leaks into an estimate. The scenario is simulated afresh in each process (the
simulator is seeded too), so the comparison covers the simulator as well.
"""
from __future__ import annotations

import hashlib
import json
import subprocess
import sys

FRAMES = 8

_CHILD = f"""
import hashlib, json
from stereonav.hil import decode_stream, load_scenario, select, telecommands
from stereonav.hil.targets import run_inproc
sc = load_scenario("debris-approach", {FRAMES})
tc, _ = telecommands(sc)
tms, errors = decode_stream(run_inproc(tc))
assert not errors
est = select(tms, "ESTIMATE")
det = b"".join(t.raw for t in tms if t.name != "CYCLES")
print(json.dumps({{"tc": hashlib.sha256(tc).hexdigest(), "tm": hashlib.sha256(det).hexdigest(),
                  "n": len(est), "rows": len(sc.rows), "status": [t.fields["status"] for t in est],
                  "sigma": [[float(x).hex() for x in t.fields["sigma"]] for t in est]}}))
"""


def _child() -> dict:
    out = subprocess.run([sys.executable, "-c", _CHILD], check=True, capture_output=True, text=True, timeout=600)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _here() -> dict:
    from stereonav.hil import decode_stream, load_scenario, select, telecommands
    from stereonav.hil.targets import run_inproc
    sc = load_scenario("debris-approach", FRAMES)
    tc, _ = telecommands(sc)
    tms, errors = decode_stream(run_inproc(tc))
    assert not errors
    est = select(tms, "ESTIMATE")
    det = b"".join(t.raw for t in tms if t.name != "CYCLES")
    return {"tc": hashlib.sha256(tc).hexdigest(), "tm": hashlib.sha256(det).hexdigest(), "n": len(est),
            "rows": len(sc.rows), "status": [t.fields["status"] for t in est],
            "sigma": [[float(x).hex() for x in t.fields["sigma"]] for t in est]}


def test_two_processes_give_bit_identical_estimates():
    a, b = _child(), _child()
    assert a["n"] == a["rows"] >= FRAMES - 1  # one ESTIMATE per frame pair
    assert sum(s == 0 for s in a["status"]) >= a["n"] - 2  # a real run, not a row of failures
    assert a == b
    assert _here() == a
