"""Campaign kinds: which trial, summary, report and console lines a preset's campaign uses.

A preset chooses its kind with ``[montecarlo] kind`` (default ``"debris"``). Each kind names four
functions by ``"module:function"``, imported where they run (the trial function on every
worker), so a kind's module is loaded only by the campaigns that use it:

* ``trial(preset, seed, *, method, mode, frames) -> {"arrays": {...}, "scalars": {...}}``
* ``summary(store, cfg, config_hash) -> dict`` (written to ``summary.json``)
* ``report(out_dir, store, cfg, summary) -> Path`` (``report.html`` and its plots)
* ``lines(summary) -> list[str]`` (what ``stereonav run`` prints when it is done)

========== ================================================= ====================================
kind       module                                            scenario
========== ================================================= ====================================
debris     ``trials`` / ``summary`` / ``report``             stereo motion of a tumbling target
formation  ``stereonav.montecarlo.formation``                paper 002 relative-navigation filter
separation ``stereonav.montecarlo.separation``               paper 001 monocular pose
========== ================================================= ====================================
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Callable

__all__ = ["CampaignKind", "KINDS", "campaign_kind", "resolve"]


@dataclass(frozen=True)
class CampaignKind:
    name: str
    trial: str
    summary: str
    report: str
    lines: str


def _kind(name: str, module: str) -> CampaignKind:
    return CampaignKind(name, f"{module}:trial", f"{module}:build_summary", f"{module}:write_report",
                        f"{module}:summary_lines")


KINDS: dict[str, CampaignKind] = {
    "debris": CampaignKind("debris", "stereonav.montecarlo.trials:debris_trial",
                           "stereonav.montecarlo.summary:build_summary",
                           "stereonav.montecarlo.report:write_report",
                           "stereonav.montecarlo.summary:summary_lines"),
    "formation": _kind("formation", "stereonav.montecarlo.formation"),
    "separation": _kind("separation", "stereonav.montecarlo.separation"),
}


def campaign_kind(preset: dict) -> CampaignKind:
    """The campaign kind of a (validated) preset."""
    name = str(preset.get("montecarlo", {}).get("kind", "debris"))
    if name not in KINDS:
        raise ValueError(f"montecarlo.kind = {name!r}: not a campaign kind (known: {', '.join(KINDS)})")
    return KINDS[name]


def resolve(spec: str) -> Callable:
    """The function named by ``"module:function"``; a clear ValueError if it does not exist."""
    mod_name, _, fn_name = spec.partition(":")
    if not mod_name or not fn_name:
        raise ValueError(f"function spec must be 'module:function', got {spec!r}")
    try:
        mod = importlib.import_module(mod_name)
    except ImportError as exc:
        raise ValueError(f"cannot import {mod_name!r} for {spec!r}: {exc}") from exc
    fn = getattr(mod, fn_name, None)
    if not callable(fn):
        raise ValueError(f"{mod_name!r} has no function {fn_name!r} (from {spec!r})")
    return fn
