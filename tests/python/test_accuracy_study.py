"""The accuracy study's cells (docs/results.md §1): named settings as methods, and a cell whose
pairs all fail yields NaN statistics instead of an exception."""
import math

import stereonav.accuracy as acc
from stereonav.estimator_settings import NAMED_SETTINGS


def test_named_setting_runs_as_a_method_of_the_study():
    assert "paper-4M" in NAMED_SETTINGS
    c = acc._cell((80.0, 0.75, "paper-4M", 3, 1))
    assert c["method"] == "paper-4M" and c["pairs"] == 3 and c["failures"] == 0
    assert math.isfinite(c["rot_rms_ratio"]) and c["rc_max_m"] >= c["rc_rms_m"] / 2


def test_a_cell_whose_pairs_all_fail_reports_nan_not_an_exception():
    # min_inliers above the 60 landmarks: every pair is NO_CONSENSUS / TOO_FEW_POINTS.
    c = acc._cell((20.0, 0.75, "fast", 2, 1, {"min_inliers": 200}))
    assert c["failures"] == 2
    assert math.isnan(c["rot_rms_ratio"]) and math.isnan(c["crb_rot_deg"])
