"""Flight image front-end (``stereonav.flight.FrontEnd``, C++ on Debian's OpenCV) against the same
pipeline assembled from plain ``cv2`` calls (``cv2_frontend.Cv2FrontEnd``, pip's OpenCV), on the
same rendered debris-approach frames, single core (process pinned to one CPU, cv2 with one thread).

Cases: ``roi`` — the image-mode window of the debris approach at 30 m (the preset's region of
interest: the fixed window of the trial, fitted to the target); ``1024`` — a 1024 x 1024 window
with the target at 6 m filling most of it (both front-ends search disparities for 4..150 m).
Frames are rendered first; then the two front-ends process the sequence alternately, ``--repeat``
times, and the best (minimum) median time per stereo pair of each is kept. Reported per case and
front-end: median ms per pair, the ratio cv2 / flight, the correspondence inlier ratio
(``stereonav.montecarlo.frontend.surface_truth``) and correspondences per pair.

    .venv/bin/python tools/bench/bench_frontend_vs_cv2.py [--frames 12] [--repeat 3] [--markdown FILE] [--tiny]
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))


def _single_core():
    import cv2

    cv2.setNumThreads(1)
    try:
        cpu = sorted(os.sched_getaffinity(0))[-1]
        os.sched_setaffinity(0, {cpu})
    except (AttributeError, OSError):
        pass


def run_case(name, range_m, window, frames, repeat):
    from cv2_frontend import Cv2FrontEnd

    from stereonav.frontend_study import evaluate_sequence, render_sequence
    from stereonav.montecarlo.frontend import flight_front_end
    from stereonav.sim.scenario import load_preset

    base = load_preset("debris-approach")
    r0 = np.asarray(base["relative"]["r0_m"], float)
    p = load_preset("debris-approach", {"relative.r0_m": list(map(float, r0 / np.linalg.norm(r0) * range_m))})
    rig, shape, truth, fr = render_sequence(p, 11, frames, window=window)
    h, w = next(f for f in fr if f is not None)[0].shape
    min_r = 4.0 if range_m < 10 else 10.0
    best = {}
    for _ in range(repeat):
        for label, make in (("flight", lambda: flight_front_end(rig, min_range_m=min_r)),
                            ("cv2", lambda: Cv2FrontEnd(rig.focal_px, rig.baseline_m, min_range_m=min_r))):
            r = evaluate_sequence(rig, shape, truth, fr, make())
            t = float(np.median(r["time_s"][1:])) if r["time_s"].size > 1 else float(np.median(r["time_s"]))
            if label not in best or t < best[label]["ms"] / 1e3:
                best[label] = {"ms": 1e3 * t, "inlier_ratio": float(r["true"].sum() / max(r["count"].sum(), 1)),
                               "count_median": float(np.median(r["count"])) if r["count"].size else 0.0}
    return {"case": name, "image_px": [int(w), int(h)], "range_m": range_m, "frames": frames,
            "flight": best["flight"], "cv2": best["cv2"], "ratio_cv2_over_flight": best["cv2"]["ms"] / best["flight"]["ms"]}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=12)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--markdown", type=Path)
    ap.add_argument("--tiny", action="store_true", help="smoke mode: 3 frames, 1 repeat, the ROI case only")
    a = ap.parse_args(argv)
    _single_core()
    cases = [("roi", 30.0, None)] if a.tiny else [("roi", 30.0, None), ("1024", 6.0, (1024, 1024))]
    frames, repeat = (3, 1) if a.tiny else (a.frames, a.repeat)
    rows = []
    for name, rng, win in cases:
        r = run_case(name, rng, win, frames, repeat)
        print(json.dumps(r), flush=True)
        rows.append(r)
    md = ["| case | image [px] | flight ms/pair | cv2 ms/pair | ratio cv2/flight | inlier ratio flight | inlier ratio cv2 "
          "| rows/pair flight | rows/pair cv2 |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        md.append(f"| {r['case']} ({r['range_m']:g} m) | {r['image_px'][0]}x{r['image_px'][1]} | {r['flight']['ms']:.2f} | "
                  f"{r['cv2']['ms']:.2f} | {r['ratio_cv2_over_flight']:.2f} | {r['flight']['inlier_ratio']:.3f} | "
                  f"{r['cv2']['inlier_ratio']:.3f} | {r['flight']['count_median']:.0f} | {r['cv2']['count_median']:.0f} |")
    print("\n".join(md))
    if a.markdown:
        a.markdown.write_text("\n".join(md) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
