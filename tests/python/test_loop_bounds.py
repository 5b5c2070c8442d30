"""Every loop of the Eigen-only flight core has a bound (issue 10 item 4, Power of Ten rule 2):
tools/loop_bounds.py finds each `for`/`while` in flight/src and flight/include (not the OpenCV
front-end) and classifies its limit -- a constant of capacities.hpp, an integer literal, or a
variable whose bound is a checked precondition (its hand-kept list) -- and the table in
docs/robustness.md is exactly what the source gives. A new loop without a recognised bound, or a
stale table, fails here."""
import importlib.util
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
TOOL = ROOT / "tools" / "loop_bounds.py"
spec = importlib.util.spec_from_file_location("stereonav_loop_bounds", TOOL)
lb = importlib.util.module_from_spec(spec)
sys.modules[spec.name] = lb
spec.loader.exec_module(lb)


def test_every_core_loop_is_bounded_and_the_table_is_current():
    r = subprocess.run([sys.executable, str(TOOL), "--check"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_the_scanner_sees_loops_and_refuses_an_unbounded_one(tmp_path):
    rows, unknown = lb.scan()
    assert sum(r["count"] for r in rows.values()) > 80  # the core has ~100 loops
    assert not unknown
    # Comments are not loops; a loop on an unknown variable is not bounded; capacity names are.
    src = "// for (;;) in a comment\nvoid f(int n) { for (int i = 0; i < n; ++i) {} while (k < cap::kMaxLandmarks) {} }\n"
    p = tmp_path / "x.cpp"
    p.write_text(lb.strip(src))
    found = list(lb.loops(p))
    assert [kw for kw, _ in found] == ["for", "while"]
    consts = lb.capacity_names()
    assert "kMaxLandmarks" in consts
    assert lb.classify("src/x.cpp", *found[0], consts) is None
    assert lb.classify("src/x.cpp", *found[1], consts)[0] == "constant"
    assert lb.classify("src/x.cpp", "for", "int i = 5; i >= 0; --i", consts)[1] == "6"
