"""stereonav ransac-table: paper 000 eq 16 analytic values and the flight estimator's empirical rate."""
from __future__ import annotations

import json
import math

import pytest

from stereonav.montecarlo import ransac


def _direct(w, n, k, T=60):
    I = round(w * T)
    if n > I:
        return 1.0
    q = math.comb(I, n) / math.comb(T, n)
    return (1.0 - q) ** k


@pytest.mark.parametrize("w", ransac.W_VALUES)
@pytest.mark.parametrize("n", ransac.N_VALUES)
@pytest.mark.parametrize("k", ransac.K_VALUES)
def test_analytic_matches_math_comb(w, n, k):
    assert ransac.analytic_failure(w, n, k) == pytest.approx(_direct(w, n, k), rel=1e-9, abs=1e-300)


def test_analytic_spot_values():
    # I = 30 of T = 60, n = 5: q = C(30,5)/C(60,5) = 142506/5461512
    q = 142506 / 5461512
    assert ransac.analytic_failure(0.5, 5, 100) == pytest.approx((1 - q) ** 100, rel=1e-12)
    assert ransac.analytic_failure(0.25, 20, 1000) == 1.0  # C(15, 20) = 0: never an all-inlier sample
    assert ransac.analytic_failure(0.75, 2, 1000) == pytest.approx(0.0, abs=1e-300)


def test_table_json_plot_and_recommendations(tmp_path, capsys):
    pytest.importorskip("stereonav.flight")
    from stereonav.cli import main

    rc = main(["ransac-table", "--out", str(tmp_path), "--trials", "40", "--workers", "1", "--no-progress",
               "--interval-trials", "0"])
    assert rc == 0
    printed = capsys.readouterr().out
    cells = json.loads((tmp_path / "ransac_table.json").read_text())
    assert isinstance(cells, list) and len(cells) == 36
    assert {(c["w"], c["n"], c["k"]) for c in cells} == {(w, n, k) for w in ransac.W_VALUES
                                                          for n in ransac.N_VALUES for k in ransac.K_VALUES}
    for c in cells:
        assert {"w", "n", "k", "T", "analytic", "empirical", "trials"} <= set(c)
        assert c["T"] == 60 and 0 < c["w"] < 1
        assert c["analytic"] == pytest.approx(_direct(c["w"], c["n"], c["k"]), rel=1e-9, abs=1e-300)
        if c["n"] < 3:
            assert c["empirical"] is None and c["trials"] == 0
        else:
            assert c["trials"] == 40 and 0.0 <= c["empirical"] <= 1.0
            # binomial agreement: 5 sigma (+ 1/trials for the discreteness)
            sd = math.sqrt(max(c["analytic"] * (1 - c["analytic"]), 1e-12) / 40)
            assert abs(c["empirical"] - c["analytic"]) <= 5 * sd + 1 / 40, c
    assert (tmp_path / "ransac_table.png").stat().st_size > 5000
    md = (tmp_path / "ransac_recommendations.md").read_text()
    for head in ("## 1.", "## 2.", "## 3."):
        assert head in md and head in printed
    assert "Not supported in general" in md  # k matters a lot in the middle of the table


def test_empirical_rate_of_flight_estimator_agrees_with_eq16():
    """A tighter check on one cell where the failure is neither 0 nor 1: w = 50 %, n = 5, k = 100."""
    pytest.importorskip("stereonav.flight")
    r = ransac.empirical_cell(0.5, 5, 100, 400, "fast", 123)
    p = ransac.analytic_failure(0.5, 5, 100)  # 0.071
    sd = math.sqrt(p * (1 - p) / 400)
    assert abs(r["never"] / 400 - p) < 4 * sd
    assert r["iterations_mean"] == 100.0  # confidence = 1: no early stop
