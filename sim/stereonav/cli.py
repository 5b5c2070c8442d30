"""The stereonav command line: `stereonav COMMAND ...` (see `stereonav --help`)."""
from __future__ import annotations

import argparse
import os
import sys

# One BLAS thread per process: campaigns parallelise over processes (before numpy is imported).
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")


def _cmd_demo(args: argparse.Namespace) -> int:
    from stereonav.demo import main as demo_main

    return demo_main()


def _cmd_run(args: argparse.Namespace) -> int:
    from stereonav.montecarlo.campaign import CampaignConfig, ConfigMismatch, run_campaign
    from stereonav.montecarlo.kinds import campaign_kind, resolve
    from stereonav.montecarlo.trials import limit_frames
    from stereonav.sim.scenario import PresetError, apply_override, load_preset

    try:
        overrides: dict = {}
        for s in args.set or []:
            overrides = apply_override(s, overrides)
        preset = load_preset(args.scenario, overrides)
    except PresetError as exc:
        print(f"stereonav run: {exc}", file=sys.stderr)
        return 2
    mc = preset.get("montecarlo", {})
    try:
        kind = campaign_kind(preset)
    except ValueError as exc:
        print(f"stereonav run: {exc}", file=sys.stderr)
        return 2
    trials = args.trials if args.trials is not None else int(mc.get("trials", 100))
    seed = args.seed if args.seed is not None else int(mc.get("seed", 0))
    method = args.method or preset.get("estimator", {}).get("method", "fast")
    frames = args.frames if args.frames is not None else mc.get("frames")
    if frames is not None:
        preset = limit_frames(preset, int(frames))
    out = args.out or os.path.join("out", preset["scenario"]["name"])
    try:
        cfg = CampaignConfig(scenario=preset["scenario"]["name"], preset=preset, trials=trials, seed=seed,
                             method=method, mode=args.mode, frames=frames, overrides=overrides,
                             trial_fn=args.trial_fn or kind.trial)
        res = run_campaign(cfg, out, workers=args.workers, scheduler=args.scheduler, progress=not args.no_progress,
                           report=not args.no_report, retry_errors=args.retry_errors)
    except ConfigMismatch as exc:
        print(f"stereonav run: {exc}", file=sys.stderr)
        return 3
    except ValueError as exc:
        print(f"stereonav run: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    s, t = res.summary, res.timing
    print(f"campaign {cfg.scenario}: {s['trials']['ok']} ok / {s['trials']['error']} error trials; "
          f"ran {res.ran} trials in {t['wall_s']:.1f} s")
    for line in resolve(kind.lines)(s):
        print(line)
    print(f"summary: {res.out_dir / 'summary.json'}")
    if res.report is not None:
        print(f"report:  {res.report.resolve()}")
    return 0


def _cmd_ransac_table(args: argparse.Namespace) -> int:
    from stereonav.montecarlo.ransac import run_ransac_table

    res = run_ransac_table(args.out, trials=args.trials, method=args.method, seed=args.seed,
                           workers=args.workers, progress=not args.no_progress, interval_trials=args.interval_trials)
    print(res["recommendations_text"])
    print(f"table: {res['json_path']}")
    print(f"plot:  {res['plot_path']}")
    print(f"recommendations: {res['md_path']}")
    return 0


def _cmd_accuracy(args: argparse.Namespace) -> int:
    from stereonav.accuracy import main as accuracy_main

    return accuracy_main(args.out, args.pairs, args.workers, tuple(args.methods.split(",")), args.tracker)


def _cmd_hil(args: argparse.Namespace) -> int:
    # HIL driver (issue 9): docs/hil.md.
    from stereonav.hil import TargetUnavailable, run_hil

    try:
        s = run_hil(args.target, args.scenario, args.frames, args.out, link=args.link, fsw=args.fsw, seed=args.seed,
                    method=args.method, hk_period_frames=args.hk_period, timeout_s=args.timeout,
                    pipeline=args.pipeline)
    except TargetUnavailable as exc:
        print(f"stereonav hil: {exc}", file=sys.stderr)
        return 2
    print(f"stereonav hil: {s['target']} ({s['link']}): {s['estimates']} estimates of {s['pairs_sent']} pairs, "
          f"events {s['events']}, exit code {s['exit_code']}, {s['wall_s']:.2f} s")
    if s.get("mode") == "FILTER":  # issue 9, FILTER mode: position/velocity errors of the filter
        print(f"  position error median {s['pos_err_m'].get('median', float('nan')):.4f} m (final "
              f"{s['pos_err_m_final'] or float('nan'):.4f} m), velocity error median "
              f"{s['vel_err_mps'].get('median', float('nan')):.5f} m/s; estimates sha256 {s['estimates_sha256'][:16]}")
    else:
        print(f"  rotation error median {s['rot_err_deg'].get('median', float('nan')):.4f} deg, r_c error median "
              f"{s['rc_err_m'].get('median', float('nan')):.4f} m; estimates sha256 {s['estimates_sha256'][:16]}")
    print(f"  wrote {args.out}/tm.bin, telemetry.jsonl, estimates.csv, summary.json")
    return 0 if s["exit_code"] == 0 and s["decode_errors"] == 0 else 1
def _cmd_frontend_accuracy(args: argparse.Namespace) -> int:
    from stereonav.frontend_study import frontend_accuracy, markdown_table
    res = frontend_accuracy(args.out, trials=args.trials, frames=args.frames, progress=not args.no_progress)
    print(markdown_table(res["bins"]))
    print(f"written: {args.out}/frontend_accuracy.json, {args.out}/frontend_accuracy.png")
    return 0
def _cmd_fig3(args: argparse.Namespace) -> int:
    from stereonav.fig3 import main as fig3_main
    return fig3_main(args.out, args.samples, args.seed)
def _cmd_pcrb(args: argparse.Namespace) -> int:
    from stereonav.pcrb import main as pcrb_main
    from stereonav.sim.scenario import parse_override
    return pcrb_main(args.preset, args.trials, args.seed, args.out, dict(parse_override(s) for s in args.set),
                     args.ideal_seeds)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="stereonav", description="stereonav: stereo motion determination of an "
                                "uncooperative target - simulation, Monte Carlo, reports.")
    sub = p.add_subparsers(dest="command", required=True)
    d = sub.add_parser("demo", help="end-to-end demo of the flight stages (triangulation, cost)")
    d.set_defaults(func=_cmd_demo)

    r = sub.add_parser("run", help="Monte Carlo campaign of a scenario preset (resumable; see docs/montecarlo.md)",
                       description="Run N seeded trials of a preset with its [montecarlo] dispersions, storing each "
                       "finished trial in OUT/campaign.sqlite; re-run the same command to resume an interrupted "
                       "campaign. Writes OUT/summary.json, OUT/timing.json and OUT/report.html.")
    r.add_argument("scenario", help="preset name (sim/stereonav/presets/NAME.toml) or path to a .toml")
    r.add_argument("--trials", type=int, default=None, help="number of trials (default: preset montecarlo.trials)")
    r.add_argument("--seed", type=int, default=None, help="base seed; trial i uses a seed derived from (seed, i) "
                   "(default: preset montecarlo.seed)")
    r.add_argument("--workers", type=int, default=max(1, os.cpu_count() or 1),
                   help="local worker processes (1 = in-process; default: CPU count)")
    r.add_argument("--out", default=None, help="campaign directory (default: out/SCENARIO)")
    r.add_argument("--method", choices=("fast", "paper"), default=None,
                   help="frame-linking estimator (default: preset estimator.method)")
    r.add_argument("--mode", choices=("measurements", "images"), default="measurements",
                   help="inject simulated measurements, or render stereo images and run the image front-end")
    r.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a preset value (repeatable), "
                   "e.g. --set camera.baseline_m=0.5")
    r.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on a Dask distributed cluster (e.g. tcp://10.0.0.5:8786) instead of local processes")
    r.add_argument("--frames", type=int, default=None, help="frames per trial (default: preset montecarlo.frames, "
                   "else the preset's full duration)")
    r.add_argument("--retry-errors", action="store_true", help="on resume, re-run trials stored with status 'error'")
    r.add_argument("--no-report", action="store_true", help="skip report.html and the plots")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    r.add_argument("--trial-fn", default=None, metavar="MODULE:FUNCTION", help=argparse.SUPPRESS)
    r.set_defaults(func=_cmd_run)

    a = sub.add_parser("accuracy", help="estimator accuracy against the Cramer-Rao bound by range and inlier ratio")
    a.add_argument("--out", default="out/accuracy", help="output folder (JSON, markdown table, plot)")
    a.add_argument("--pairs", type=int, default=200, help="frame pairs per cell (default 200)")
    a.add_argument("--workers", type=int, default=2, help="processes (default 2)")
    a.add_argument("--methods", default="fast,paper", help="comma-separated methods (default fast,paper)")
    a.add_argument("--tracker", action="store_true",
                   help="instead: the tracker study (key-frame spacing, constant-rate prior) on the debris trajectory")
    a.set_defaults(func=_cmd_accuracy)
    t = sub.add_parser("ransac-table", help="paper 000's RANSAC failure study: analytic (1-q)^k beside the "
                       "flight estimator's empirical rate")
    t.add_argument("--out", default="out/ransac-table", help="output directory (default: out/ransac-table)")
    t.add_argument("--trials", type=int, default=200, help="estimator runs per cell (default: 200)")
    t.add_argument("--method", choices=("fast", "paper"), default="fast", help="estimator method (default: fast)")
    t.add_argument("--seed", type=int, default=0, help="base seed (default: 0)")
    t.add_argument("--workers", type=int, default=max(1, os.cpu_count() or 1), help="local worker processes")
    t.add_argument("--interval-trials", type=int, default=2, help="debris trials per key-frame spacing for the "
                   "check of the paper's third recommendation (0 = skip; default: 2)")
    t.add_argument("--no-progress", action="store_true", help="no progress bar")
    t.set_defaults(func=_cmd_ransac_table)
    # ---- hil (issue 9) ----
    h = sub.add_parser("hil", help="run a scenario through the flight pipeline over its CCSDS packet link "
                       "(in process, host stereonav-fsw, aarch64 stereonav-fsw under qemu)",
                       description="Send the scenario's telecommands (CONFIGURE, one FRAME per frame pair, a final "
                       "REQUEST_HK) to the target and write DIR/tm.bin (raw telemetry), telemetry.jsonl, "
                       "estimates.csv and summary.json. docs/hil.md, docs/packets.md.")
    h.add_argument("--target", choices=("inproc", "host", "aarch64"), default="inproc")
    h.add_argument("--scenario", default="debris-approach", help="preset name (default debris-approach; "
                   "cubesat-separation runs the MONO_POSE mode, formation-flying-close / formation-flying the "
                   "FILTER mode)")
    h.add_argument("--pipeline", choices=("auto", "stereo", "mono", "filter"), default="auto", help="pipeline mode: "
                   "auto = MONO_POSE for separation-campaign presets, FILTER for formation-campaign presets, else "
                   "STEREO_MOTION (default auto)")
    h.add_argument("--frames", type=int, default=50, help="frames of the scenario (default 50)")
    h.add_argument("--out", default="out/hil", help="output directory (default out/hil)")
    h.add_argument("--link", choices=("pipe", "pty"), default="pipe", help="host/aarch64: stdin/stdout pipe or a pty "
                   "(--device) (default pipe)")
    h.add_argument("--fsw", default=None, metavar="PATH", help="stereonav-fsw to run (default $STEREONAV_FSW or "
                   "build/host/flight/stereonav-fsw; aarch64: $STEREONAV_FSW_AARCH64 or build/aarch64/flight/...)")
    h.add_argument("--seed", type=int, default=None, help="trial seed (default: preset montecarlo.seed)")
    h.add_argument("--method", choices=("fast", "paper"), default=None, help="estimator method (default: preset)")
    h.add_argument("--hk-period", type=int, default=0, help="HOUSEKEEPING + CYCLES every N frames (0 = only at the end)")
    h.add_argument("--timeout", type=float, default=300.0, help="seconds to wait for the target (default 300)")
    h.set_defaults(func=_cmd_hil)
    # --- image front-end accuracy (flight/vision) ---
    fa = sub.add_parser("frontend-accuracy", help="the flight image front-end on rendered debris-approach images by "
                        "range bin: inlier ratio, sub-pixel error, tracked landmarks (docs/frontend.md)")
    fa.add_argument("--out", default="out/frontend-accuracy", help="output folder (JSON and plot)")
    fa.add_argument("--trials", type=int, default=3, help="trials (random attitudes) per range bin (default 3)")
    fa.add_argument("--frames", type=int, default=8, help="frames per trial (default 8)")
    fa.add_argument("--no-progress", action="store_true", help="no progress bar")
    fa.set_defaults(func=_cmd_frontend_accuracy)
    g = sub.add_parser("fig3", help="paper 002's Fig. 3 (stereo depth error vs range, eq 3 beside Monte Carlo) and "
                       "the filter's reach against range")
    g.add_argument("--out", default="docs/results/formation", help="output directory (default: docs/results/formation)")
    g.add_argument("--samples", type=int, default=4000, help="noisy pixel pairs per range (default 4000)")
    g.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    g.set_defaults(func=_cmd_fig3)
    pc = sub.add_parser("pcrb", help="posterior Cramer-Rao bound of a formation preset, the flight filter's RMS "
                        "position error against it (docs/filter.md)")
    pc.add_argument("preset", help="formation preset (formation-flying, formation-flying-close)")
    pc.add_argument("--trials", type=int, default=100, help="filter trials (default 100)")
    pc.add_argument("--seed", type=int, default=0, help="campaign seed (default 0: the trials of `stereonav run`)")
    pc.add_argument("--out", default="docs/results/formation", help="output directory (default: docs/results/formation)")
    pc.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="preset override (repeatable)")
    pc.add_argument("--ideal-seeds", type=int, default=0, help="also score an ideal linear Kalman filter of the bound's "
                    "model on the NEES goal over this many seeds (default 0: no)")
    pc.set_defaults(func=_cmd_pcrb)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
