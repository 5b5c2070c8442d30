"""Bounded worst-case cost (issue 10 item 4, docs/robustness.md "Worst-case cost"): under valgrind
callgrind, the most expensive single MotionEstimator::estimate call over adversarial frames (all
outliers at kMaxLandmarks rows, 256 good rows, 256 rows below the specified inlier ratio, 256
collinear landmarks) costs at most 1.5x the most expensive nominal frame (the debris preset at
20 m and 80 m, 60 landmarks, w = 0.75), for both methods, in the bounded configuration
(min_inlier_ratio = 0.75, max_points = 80). Instruction counts are exact and repeatable; the check
can fail (the default configuration, without the bounds, is 4x to 25x over: see the table)."""
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TOOL = ROOT / "tools" / "profile" / "worst_case.py"


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="needs valgrind (tools/apt-packages.txt)")
@pytest.mark.timeout(900)
def test_worst_adversarial_frame_costs_at_most_1_5_nominal():
    # The driver of `make test-host` when it is built (RelWithDebInfo); else the tool builds its own.
    drv = ROOT / "build" / "host" / "tools" / "bench" / "stereonav_worst_case"
    cmd = [sys.executable, str(TOOL), "--check"] + (["--driver", str(drv)] if drv.exists() else [])
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert r.returncode in (0, 1), r.stderr
    out = json.loads(r.stdout.splitlines()[-1])
    for method in ("fast", "paper"):
        s = out["summary"][method]
        assert s["adversarial"] <= 1.5 * s["nominal"], (method, s)
    data = out["data"]
    # The adversarial frames did what they are for: all outliers found no consensus, and the
    # bound capped the RANSAC loop (an all-outlier frame is not cheaper than 1 % of nominal by
    # accident of an early return).
    for method in ("fast", "paper"):
        assert data[f"{method}|bounded|all-outliers-max|20"]["statuses"] == ["no_consensus"]
        assert data[f"{method}|bounded|nominal|20"]["statuses"] == ["ok"]
        assert data[f"{method}|bounded|all-outliers-max|20"]["max"] > 0.01 * out["summary"][method]["nominal"]
    assert r.returncode == 0
