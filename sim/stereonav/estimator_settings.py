"""Named settings of the frame-pair estimator (``EstimatorConfig`` keyword arguments).

``NAMED_SETTINGS[name]`` is a dict of ``stereonav.flight.EstimatorConfig`` keywords; the accuracy
study accepts the names as methods (``stereonav accuracy --methods fast,paper,paper-4M``). Each
entry is documented with the measurement that chose it (docs/results.md §1 and §4).
"""
from __future__ import annotations

# Paper 000's method (RANSAC + DE on the unit-vector cost L of eq 13, DE refinement on all
# inliers) within issue 3's budget of 4 M callgrind instructions per frame pair (60 landmarks,
# w = 0.75): n = 3 (the paper's n <= 5), the adaptive stop at the default confidence 0.999,
# DE/rand/1/bin with NP = 8 and G = 8 per sample, F = 0.7, CR = 0.9, and a final DE of G = 20
# on all inliers. 2.95 M instructions at 80 m and 3.22 M at 20 m (x86-64; docs/results.md §4), and
# at 80 m -- the only range paper 000 reports figures for (§5: maximum errors 1.2 m and 0.2° at
# the initial 80 m) -- the same accuracy as the paper method at its study budget (NP 20, G 30,
# refinement G 40, 7x the instructions): docs/results.md §1.
PAPER_4M = dict(method="paper", sample_size=3, de_population=8, de_generations=8, de_refine_generations=20,
                de_F=0.7, de_CR=0.9, de_strategy="rand1bin")

NAMED_SETTINGS: dict[str, dict] = {"paper-4M": PAPER_4M}
