"""``report.html`` and its PNG plots, from the stored trials and the summary.

Plots (matplotlib, Agg backend, written next to the report):

* ``errors_vs_time.png`` — rotation, r_c, angular-velocity and centroid errors against time:
  median and 5–95 % band across trials at each frame pair, with the median Cramér–Rao bound.
* ``errors_vs_range.png`` — the same errors against the true range: per trial the RMS error in
  2.5 m range cells, then the median and 5–95 % band of those across trials, with the RMS bound.
* ``inlier_ratio.png`` — inlier ratio seen by the estimator (num_inliers / rows) and the true
  ratio against time (median, 5–95 % band), and the failure rate by range bin.
* ``stereo_frame.png`` — one rendered stereo frame of trial 0 (``stereonav.sim.render``).
* ``crb_ratio.png`` — RMS / median / 90th-percentile Cramér–Rao ratio by range bin.

The HTML is static (relative image links) with tables: campaign, results by range bin, this run
beside paper 000's headline numbers and beside the bound, and the error trials. A small script
sets ``data-images-loaded="n/m"`` on ``<html>`` after load (a self-check used by the tests).
"""
from __future__ import annotations

import html
import os
from pathlib import Path

import numpy as np

from .summary import load_campaign_arrays

__all__ = ["write_report"]

_PANELS = (("rot_err_deg", "crb_rot_deg", "rotation error [deg]"), ("rc_err_m", "crb_rc_m", "r_c error [m]"),
           ("omega_err_deg_s", None, "angular velocity error [deg/s]"), ("centroid_err_m", None, "centroid error [m]"))


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _per_trial(a: dict, tag: np.ndarray, key: str) -> np.ndarray:
    """(n_trials, P_max) matrix of one per-pair array, NaN-padded, masked to OK scored pairs."""
    trials = np.unique(tag)
    pmax = max((int((tag == t).sum()) for t in trials), default=0)
    m = np.full((trials.size, pmax), np.nan)
    if key not in a:
        return m
    v = np.asarray(a[key], dtype=np.float64)
    if key not in ("crb_rot_deg", "crb_rc_m", "inlier_ratio_true", "t_s", "range_m"):
        v = np.where((a["status"] == 0) & a["has_data"], v, np.nan)
    else:
        v = np.where(a["has_data"], v, np.nan)
    for r, t in enumerate(trials):
        x = v[tag == t]
        m[r, : x.size] = x
    return m  # (n_trials, P_max)


def _band(m: np.ndarray):
    with np.errstate(all="ignore"):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            return (np.nanpercentile(m, 5, axis=0), np.nanmedian(m, axis=0), np.nanpercentile(m, 95, axis=0))


def _plot_vs_time(plt, a, tag, path):
    tmax = float(np.nanmax(a["t_s"])) if a["t_s"].size else 1.0
    width = max(float(np.nanmedian(np.diff(np.unique(a["t_s"])))) if a["t_s"].size > 1 else 1.0, tmax / 150.0)
    edges = np.arange(0.0, tmax + width, width)
    mid = 0.5 * (edges[1:] + edges[:-1])
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    for ax, (key, bkey, label) in zip(axes.ravel(), _PANELS):
        m = _cells(a, tag, key, "t_s", edges)
        if np.isfinite(m).any():
            lo, med, hi = _band(m)
            ax.fill_between(mid, lo, hi, color="C0", alpha=0.25, lw=0, step="mid", label="5-95 % of trials")
            ax.plot(mid, med, color="C0", lw=1.0, drawstyle="steps-mid", label="median of per-trial RMS")
            if bkey and bkey in a:
                ax.plot(mid, _band(_cells(a, tag, bkey, "t_s", edges))[1], color="C3", lw=1.0, ls="--",
                        drawstyle="steps-mid", label="Cramér-Rao (RMS)")
            ax.set_yscale("log")
            ax.legend(fontsize=8, loc="upper right")
        else:
            ax.text(0.5, 0.5, "not available", ha="center", va="center", transform=ax.transAxes)
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(f"Errors against time (per-trial RMS in {width:.3g} s windows; median and 5-95 % band across trials)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _cells(a, tag, key, by, edges):
    """(n_trials, n_cells) RMS of ``key`` per trial and cell of ``a[by]`` (OK scored pairs)."""
    trials = np.unique(tag)
    out = np.full((trials.size, edges.size - 1), np.nan)
    if key not in a:
        return out
    v = np.asarray(a[key], dtype=np.float64)
    good = a["has_data"] & np.isfinite(v)
    if not key.startswith("crb_"):
        good &= a["status"] == 0
    cell = np.searchsorted(edges, a[by], side="right") - 1
    row = np.searchsorted(trials, tag)
    sel = good & (cell >= 0) & (cell < out.shape[1])
    flat = row[sel] * out.shape[1] + cell[sel]
    n = np.bincount(flat, minlength=out.size)
    ss = np.bincount(flat, weights=v[sel] ** 2, minlength=out.size)
    with np.errstate(invalid="ignore", divide="ignore"):
        rms = np.sqrt(ss / n)
    return np.where(n > 0, rms, np.nan).reshape(out.shape)


def _plot_vs_range(plt, a, tag, path):
    rmax = float(np.nanmax(a["range_m"])) if a["range_m"].size else 100.0
    edges = np.arange(0.0, rmax + 2.5, 2.5)
    mid = 0.5 * (edges[1:] + edges[:-1])
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    for ax, (key, bkey, label) in zip(axes.ravel(), _PANELS):
        m = _cells(a, tag, key, "range_m", edges)
        if np.isfinite(m).any():
            lo, med, hi = _band(m)
            ax.fill_between(mid, lo, hi, color="C0", alpha=0.25, lw=0, step="mid", label="5-95 % of trials")
            ax.plot(mid, med, color="C0", lw=1.2, drawstyle="steps-mid", label="median of per-trial RMS")
            if bkey and bkey in a:
                ax.plot(mid, _band(_cells(a, tag, bkey, "range_m", edges))[1], color="C3", ls="--", lw=1.0,
                        drawstyle="steps-mid", label="Cramér-Rao (RMS)")
            ax.set_yscale("log")
            ax.legend(fontsize=8, loc="upper left")
        else:
            ax.text(0.5, 0.5, "not available", ha="center", va="center", transform=ax.transAxes)
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("true range [m]")
    fig.suptitle("Errors against range (per-trial RMS in 2.5 m cells; bands across trials)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _plot_inliers(plt, a, tag, summary, path):
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 3.8))
    t = _band(_per_trial(a, tag, "t_s"))[1] if tag.size else np.zeros(0)
    for key, col, lab in (("inlier_ratio_true", "C2", "true (injected)"), ("inlier_ratio_seen", "C0", "seen by the estimator")):
        m = _per_trial(a, tag, key)
        if np.isfinite(m).any():
            lo, med, hi = _band(m)
            ax1.fill_between(t, lo, hi, color=col, alpha=0.2, lw=0)
            ax1.plot(t, med, color=col, lw=1.0, label=f"{lab}: median, 5-95 %")
    w = summary["inlier_ratio"]["nominal"]
    if w is not None:
        ax1.axhline(w, color="k", ls=":", lw=1, label=f"nominal w = {w:g}")
    ax1.set_xlabel("time [s]")
    ax1.set_ylabel("inlier ratio")
    ax1.set_ylim(0, 1.05)
    ax1.legend(fontsize=8, loc="lower left")
    ax1.grid(True, alpha=0.3)
    bins = summary["range_bins"]
    labels = [f"{b['range_m'][0]:g}-{b['range_m'][1]:g}" if b["range_m"][1] is not None else f">{b['range_m'][0]:g}"
              for b in bins]
    rate = [100 * (b["failure_rate"] or 0.0) for b in bins]
    ax2.bar(range(len(bins)), rate, color="C3")
    for i, b in enumerate(bins):
        ax2.text(i, rate[i], f"{b['failures']}/{b['scored']}", ha="center", va="bottom", fontsize=8)
    ax2.set_xticks(range(len(bins)), labels)
    ax2.set_xlabel("true range bin [m]")
    ax2.set_ylabel("failures [% of scored pairs]")
    ax2.grid(True, axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _plot_crb(plt, summary, path):
    bins = [b for b in summary["range_bins"] if b["scored"]]
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6))
    for ax, (name, title) in zip(axes, (("rotation", "rotation"), ("translation_rc", "r_c"))):
        x = np.arange(len(bins))
        for off, key, lab in ((-0.25, "rms_ratio", "RMS error / RMS bound"), (0.0, "median_ratio", "median per-pair ratio"),
                              (0.25, "p90_ratio", "90th percentile ratio")):
            v = [b["cramer_rao"][name][key] or np.nan for b in bins]
            ax.bar(x + off, v, width=0.25, label=lab)
        ax.axhline(1.0, color="k", lw=0.8)
        ax.set_xticks(x, [f"{b['range_m'][0]:g}-{b['range_m'][1]:g}" if b["range_m"][1] else f">{b['range_m'][0]:g}"
                          for b in bins])
        ax.set_xlabel("true range bin [m]")
        ax.set_ylabel("ratio to the Cramér-Rao bound")
        ax.set_title(title)
        ax.set_yscale("log")
        ax.grid(True, axis="y", which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _plot_frame(plt, cfg, path) -> str:
    """Render one stereo frame of trial 0; returns a caption."""
    from .seeds import trial_seed
    from .trials import render_example_frame

    left, right, cap = render_example_frame(cfg.preset, trial_seed(cfg.seed, 0))
    import textwrap

    h, w = left.shape
    fig, axes = plt.subplots(1, 2, figsize=(10, max(2.5, 5.0 * h / w + 1.2)))
    for ax, img, name in zip(axes, (left, right), ("left", "right")):
        ax.imshow(img, cmap="gray", vmin=0, vmax=255, interpolation="nearest")
        ax.set_title(f"{name} camera")
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle("\n".join(textwrap.wrap(cap, 110)), fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return cap


def _fmt(x, unit: str = "", digits: int = 4) -> str:
    if x is None:
        return "–"
    if isinstance(x, float):
        return f"{x:.{digits}g}{unit}"
    return f"{x}{unit}"


def _pct(x) -> str:
    return "–" if x is None else f"{100.0 * x:.3g} %"


def _table(head, rows) -> str:
    h = "".join(f"<th>{html.escape(str(c))}</th>" for c in head)
    body = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><thead><tr>{h}</tr></thead><tbody>{body}</tbody></table>"


def write_report(out_dir, store, cfg, summary) -> Path:
    """Write the plots and ``report.html`` into ``out_dir``; returns the report's path."""
    out = Path(out_dir)
    plt = _plt()
    a, tag, records = load_campaign_arrays(store, cfg.trials)
    if tag.size:
        a["status"] = a["status"].astype(np.int64)
        a["has_data"] = a["has_data"].astype(bool) if "has_data" in a else np.ones(tag.size, bool)
    else:
        a = {"t_s": np.zeros(0), "range_m": np.zeros(0), "status": np.zeros(0, np.int64), "has_data": np.zeros(0, bool)}
    images = []
    _plot_vs_time(plt, a, tag, out / "errors_vs_time.png")
    images.append(("errors_vs_time.png", "Errors against time: median and 5–95 % band across trials."))
    _plot_vs_range(plt, a, tag, out / "errors_vs_range.png")
    images.append(("errors_vs_range.png", "Errors against the true range, with the Cramér–Rao bound."))
    _plot_inliers(plt, a, tag, summary, out / "inlier_ratio.png")
    images.append(("inlier_ratio.png", "Inlier ratio seen by the estimator and injected; failures by range."))
    _plot_crb(plt, summary, out / "crb_ratio.png")
    images.append(("crb_ratio.png", "Accuracy relative to the per-pair Cramér–Rao bound, by range bin."))
    frame_note = ""
    try:
        cap = _plot_frame(plt, cfg, out / "stereo_frame.png")
        images.append(("stereo_frame.png", html.escape(cap)))
    except Exception as exc:  # noqa: BLE001 - the report must not fail for want of a picture
        frame_note = f"<p class='note'>No stereo frame rendered: {html.escape(repr(exc))}</p>"
        try:
            os.remove(out / "stereo_frame.png")
        except OSError:
            pass

    s = summary
    c = s["campaign"]
    camp = _table(["setting", "value"], [
        ["scenario", html.escape(c["scenario"])], ["trials (ok / error)", f"{c['trials']} ({s['trials']['ok']} / {s['trials']['error']})"],
        ["seed", c["seed"]], ["method", c["method"]], ["mode", c["mode"]],
        ["frames per trial", c["frames"] if c["frames"] is not None else "full duration"],
        ["overrides", html.escape(", ".join(f"{k}={v}" for k, v in c["overrides"].items()) or "none")],
        ["frame pairs (scored / without data)", f"{s['pairs']['scored']} / {s['pairs']['without_data']}"],
        ["failures (non-OK status)", f"{s['pairs']['failures']} ({_fmt(100 * (s['pairs']['failure_rate'] or 0), ' %', 3)})"],
        ["inlier ratio: nominal / true median / seen median",
         f"{_fmt(s['inlier_ratio']['nominal'])} / {_fmt(s['inlier_ratio']['true']['median'])} / {_fmt(s['inlier_ratio']['seen']['median'])}"],
        ["config hash", f"<code>{c['config_hash'][:16]}</code>"]])
    rows = []
    for b in s["range_bins"]:
        if not b["pairs"]:
            continue
        lo, hi = b["range_m"]
        cr = b["cramer_rao"]
        rows.append([f"[{lo:g}, {hi:g})" if hi is not None else f"≥ {lo:g}", b["scored"], b["failures"],
                     _fmt(b["rotation_deg"]["rms"]), _fmt(b["rotation_deg"]["max"]), _fmt(cr["rotation"]["bound_rms"]),
                     _fmt(cr["rotation"]["rms_ratio"], "", 3), _fmt(cr["rotation"]["median_ratio"], "", 3),
                     _fmt(cr["rotation"]["p90_ratio"], "", 3),
                     _fmt(b["translation_rc_m"]["rms"]), _fmt(b["translation_rc_m"]["max"]),
                     _fmt(cr["translation_rc"]["bound_rms"]), _fmt(cr["translation_rc"]["rms_ratio"], "", 3),
                     _fmt(cr["translation_rc"]["median_ratio"], "", 3),
                     _fmt(b["omega_deg_s"]["rms"]), _fmt(b["omega_deg_s"]["median"]), _fmt(b["centroid_m"]["rms"]),
                     _fmt(b["centroid_m"]["max"]), _pct(b.get("tracker", {}).get("rejected_fraction"))])
    bins_t = _table(["range [m]", "pairs", "failures", "rot RMS [°]", "rot max [°]", "rot CRB [°]", "rot ratio RMS",
                     "rot ratio median", "rot ratio p90", "r_c RMS [m]", "r_c max [m]", "r_c CRB [m]",
                     "r_c ratio RMS", "r_c ratio median", "ω RMS [°/s]", "ω median [°/s]", "centroid RMS [m]",
                     "centroid max [m]", "tracker rejected"], rows)
    p = s["paper_000"]
    tr = p["this_run"]
    paper_t = _table(["quantity (range ≥ 75 m, i.e. the initial 80 m)", "paper 000", "this run: max", "this run: RMS",
                      "Cramér–Rao bound (RMS)"], [
        ["rotation error [°]", _fmt(p["paper_max_rotation_deg"]), _fmt(tr["max_rotation_deg"]), _fmt(tr["rms_rotation_deg"]),
         _fmt(tr["crb_rotation_deg_rms"])],
        ["translation r_c error [m]", _fmt(p["paper_max_translation_m"]), _fmt(tr["max_translation_rc_m"]),
         _fmt(tr["rms_translation_rc_m"]), _fmt(tr["crb_translation_rc_m_rms"])],
        ["centroid position error [m] (tracker)", _fmt(p["paper_max_translation_m"]), _fmt(tr["max_centroid_m"]),
         _fmt(tr["rms_centroid_m"]), "–"],
        ["scored pairs / failures", "–", f"{tr['pairs']} / {tr['failures']}", "", ""]])
    errs = ""
    if s["trials"]["error"]:
        err_rows = [[r["idx"], r["seed"], f"<pre>{html.escape(r['traceback'] or '')}</pre>"]
                    for r in records if r["status"] == "error"][:20]
        errs = "<h2>Error trials</h2>" + _table(["trial", "seed", "traceback"], err_rows)
    figs = "\n".join(f"<figure><img src='{name}' alt='{name}'><figcaption>{cap}</figcaption></figure>"
                     for name, cap in images)
    doc = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>stereonav Monte Carlo: {html.escape(c['scenario'])}</title>
<style>
body {{ font-family: sans-serif; margin: 1.5em; max-width: 1200px; }}
table {{ border-collapse: collapse; margin: 0.5em 0 1.5em; font-size: 0.85em; }}
th, td {{ border: 1px solid #bbb; padding: 0.25em 0.5em; text-align: right; }}
th {{ background: #eee; }} td:first-child {{ text-align: left; }}
figure {{ margin: 1em 0; }} img {{ max-width: 100%; border: 1px solid #ddd; }}
figcaption, .note {{ color: #555; font-size: 0.9em; }} pre {{ text-align: left; font-size: 0.8em; white-space: pre-wrap; }}
</style></head>
<body>
<h1>Monte Carlo campaign: {html.escape(c['scenario'])}</h1>
<h2>Campaign</h2>
{camp}
<h2>This run beside paper 000 and the Cramér–Rao bound</h2>
<p class="note">Paper 000 (section 5): maximum errors of 1.2 m and 0.2° at the initial 80 m range. The bound is the
per-pair Cramér–Rao bound (DESIGN.md §6) for the same geometry and pixel noise.</p>
{paper_t}
<h2>Results by range bin</h2>
<p class="note">Errors over pairs with an OK status; ratios = error / per-pair Cramér–Rao bound (RMS: RMS error over RMS
bound; median and p90: of the per-pair ratios — at far range a single pair is near-degenerate, DESIGN.md §6). The bound
and the ratios come from the pairs where the bound was evaluated ({s['pairs'].get('crb_evaluated', '–')} of
{s['pairs']['scored']} scored pairs: the debris trial evaluates every 10th pair). ω and centroid: the flight motion
tracker after each pair; "tracker rejected": share of OK increments it rejected (innovation gate or SNR floor).</p>
{bins_t}
<h2>Plots</h2>
{figs}
{frame_note}
{errs}
<script>
window.addEventListener("load", function () {{
  var imgs = document.images, ok = 0;
  for (var i = 0; i < imgs.length; i++) {{ if (imgs[i].complete && imgs[i].naturalWidth > 0) ok++; }}
  document.documentElement.setAttribute("data-images-loaded", ok + "/" + imgs.length);
}});
</script>
</body></html>
"""
    path = out / "report.html"
    tmp = path.with_name("report.html.tmp")
    tmp.write_text(doc, encoding="utf-8")
    os.replace(tmp, path)
    return path
