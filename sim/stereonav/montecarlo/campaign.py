"""Monte Carlo campaign driver: seeded trials, local or Dask execution, SQLite storage, resume.

``run_campaign(CampaignConfig(...), out_dir)`` runs every trial of the campaign that the
directory's ``campaign.sqlite`` does not hold yet, commits each finished trial in its own
transaction as it arrives (the driver is the only writer), and writes ``summary.json``,
``timing.json`` and the report from the stored trials. Re-running the same command after an
interruption (Ctrl-C, SIGKILL, a crashed node) resumes: the primary key is the trial index, and
trial ``i`` always uses ``trial_seed(seed, i)``, so the final summary is byte-identical to that of
an uninterrupted run. A directory made with other settings is refused (config hash).

Execution back-ends:

* ``workers == 1`` and no scheduler: in-process, sequential (easiest to debug).
* ``workers > 1``: ``concurrent.futures.ProcessPoolExecutor`` with the ``spawn`` start method.
  If a worker process dies (segfault, OOM kill), the pool is rebuilt and the trials that were in
  flight are re-run; a trial that kills a worker again is run alone, and if it kills its worker
  there too it is recorded as an error ("worker process died") — the campaign goes on.
* ``scheduler="tcp://host:8786"``: a Dask distributed cluster (``distributed.Client``); every
  trial is one task. A task that fails on the cluster (e.g. ``KilledWorker``) is recorded as an
  error trial.

Trial functions: ``fn(preset, seed, *, method, mode, frames) -> {"arrays": {...}, "scalars":
{...}}`` named by ``"module:function"`` (importable on every worker); the default is the trial of
the preset's campaign kind (:mod:`stereonav.montecarlo.kinds`; :func:`stereonav.montecarlo.trials.debris_trial`
for the debris kind), whose summary and report functions the campaign uses too. The per-pair arrays the summary reads are
listed in :mod:`stereonav.montecarlo.summary`. An exception in a trial is caught in the worker
and stored with its traceback (status ``'error'``); it never stops the campaign.
"""
from __future__ import annotations

import hashlib
import importlib
import json
import os
import socket
import sys
import time
import traceback
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from .seeds import trial_seed
from .store import STORE_SCHEMA, CampaignStore, ConfigMismatch

__all__ = ["CampaignConfig", "CampaignResult", "run_campaign", "resolve_trial_fn", "execute_trial",
           "config_hash", "write_json", "DEFAULT_TRIAL_FN", "ConfigMismatch"]

DEFAULT_TRIAL_FN = "stereonav.montecarlo.trials:debris_trial"
METHODS = ("fast", "paper")
MODES = ("measurements", "images")


@dataclass
class CampaignConfig:
    """Everything that defines a campaign's results (plus ``trials``, which may grow on resume).

    ``preset`` is the validated preset dict (``load_preset(scenario, overrides)``), with
    ``frames`` already applied by :func:`stereonav.montecarlo.trials.limit_frames` if given.
    """

    scenario: str
    preset: dict
    trials: int
    seed: int = 0
    method: str = "fast"
    mode: str = "measurements"
    frames: int | None = None
    overrides: dict = field(default_factory=dict)
    trial_fn: str = DEFAULT_TRIAL_FN

    def __post_init__(self) -> None:
        if self.trials < 1:
            raise ValueError(f"trials must be >= 1, got {self.trials}")
        if self.seed < 0:
            raise ValueError(f"seed must be >= 0, got {self.seed}")
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {self.mode!r}")
        if self.frames is not None and self.frames < 2:
            raise ValueError(f"frames must be >= 2 (one frame pair), got {self.frames}")

    def identity(self) -> dict:
        """The part of the config that fixes every trial's result (hashed; ``trials`` excluded:
        trial i does not depend on the number of trials, so a campaign may be extended)."""
        from stereonav import __version__

        return {"scenario": self.scenario, "preset": _jsonable(self.preset), "seed": int(self.seed),
                "method": self.method, "mode": self.mode, "frames": self.frames,
                "overrides": _jsonable(self.overrides), "trial_fn": self.trial_fn,
                "store_schema": STORE_SCHEMA, "stereonav_version": __version__}


def _jsonable(x: Any) -> Any:
    if isinstance(x, Mapping):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    return x


def config_hash(identity: Mapping) -> str:
    """sha256 of the canonical JSON of a config identity."""
    text = json.dumps(_jsonable(identity), sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def resolve_trial_fn(spec: str) -> Callable:
    """Import ``"package.module:function"``."""
    mod, sep, name = spec.partition(":")
    if not sep or not mod or not name:
        raise ValueError(f"trial function {spec!r}: expected 'module:function'")
    fn = getattr(importlib.import_module(mod), name, None)
    if not callable(fn):
        raise ValueError(f"trial function {spec!r}: {mod} has no callable {name!r}")
    return fn


def _check_result(res: Any) -> tuple[dict, dict]:
    if not isinstance(res, Mapping) or "arrays" not in res:
        raise TypeError(f"a trial function must return a dict with 'arrays' (and 'scalars'); got {type(res).__name__}")
    arrays = {str(k): np.asarray(v) for k, v in dict(res["arrays"]).items()}
    for k, a in arrays.items():
        if a.dtype == object:
            raise TypeError(f"trial array {k!r} has dtype object")
    scalars = _jsonable(dict(res.get("scalars") or {}))
    json.dumps(scalars, allow_nan=True)  # must be JSON-serialisable
    return arrays, scalars


def execute_trial(trial_fn: str, preset: dict, index: int, seed: int, method: str, mode: str,
                  frames: int | None) -> dict:
    """Run one trial in a worker; never raises for an error in the trial itself."""
    t0 = time.perf_counter()
    worker = f"{socket.gethostname()}:{os.getpid()}"
    try:
        fn = resolve_trial_fn(trial_fn)
        arrays, scalars = _check_result(fn(preset, seed, method=method, mode=mode, frames=frames))
        return {"idx": index, "seed": seed, "status": "ok", "arrays": arrays, "scalars": scalars,
                "traceback": None, "elapsed_s": time.perf_counter() - t0, "worker": worker}
    except Exception:  # noqa: BLE001 - a trial's failure is data, not a campaign failure
        return {"idx": index, "seed": seed, "status": "error", "arrays": None, "scalars": None,
                "traceback": traceback.format_exc(), "elapsed_s": time.perf_counter() - t0, "worker": worker}


def _worker_init() -> None:
    """Pool worker set-up: one BLAS thread per process (the pool is the parallelism)."""
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")


def write_json(path: Path, obj: Any) -> None:
    """Write canonical JSON (sorted keys, 2-space indent, newline) atomically."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(obj, sort_keys=True, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    os.replace(tmp, path)


@dataclass
class CampaignResult:
    out_dir: Path
    summary: dict
    timing: dict
    report: Path | None
    ran: int
    skipped: int


class _Progress:
    """tqdm bar on stderr: trials done (including resumed ones), rate, ETA, error count."""

    def __init__(self, total: int, initial: int, enabled: bool, errors: int):
        self.errors = errors
        self.bar = None
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=initial, unit="trial", file=sys.stderr, dynamic_ncols=True,
                            smoothing=0.1, desc="trials", mininterval=0.2)
            self.bar.set_postfix(errors=errors, refresh=False)

    def update(self, status: str) -> None:
        if status == "error":
            self.errors += 1
        if self.bar is not None:
            self.bar.set_postfix(errors=self.errors, refresh=False)
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _commit(store: CampaignStore, res: dict) -> None:
    store.commit_trial(res["idx"], res["seed"], res["status"], scalars=res["scalars"], arrays=res["arrays"],
                       traceback=res["traceback"], elapsed_s=res["elapsed_s"], worker=res["worker"])


def _died(index: int, seed: int, detail: str) -> dict:
    return {"idx": index, "seed": seed, "status": "error", "arrays": None, "scalars": None,
            "traceback": detail, "elapsed_s": None, "worker": None}


def _run_local_pool(cfg: CampaignConfig, pending: list[int], workers: int, on_result: Callable[[dict], None]) -> None:
    """Process pool with at most ``workers`` trials in flight, so that when a worker dies the
    suspects are exactly the trials that were running."""
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    args = lambda i: (cfg.trial_fn, cfg.preset, i, trial_seed(cfg.seed, i), cfg.method, cfg.mode, cfg.frames)  # noqa: E731
    crashes: dict[int, int] = {}
    queue = list(pending)
    while queue:
        retry: list[int] = []
        isolated: list[int] = []
        pool = ProcessPoolExecutor(workers, mp_context=ctx, initializer=_worker_init)
        try:
            live: dict = {}
            while queue or live:
                while queue and len(live) < workers:
                    i = queue.pop(0)
                    live[pool.submit(execute_trial, *args(i))] = i
                def collect(f):
                    i = live.pop(f)
                    try:
                        on_result(f.result())
                    except BrokenProcessPool:
                        crashes[i] = crashes.get(i, 0) + 1
                        (isolated if crashes[i] >= 2 else retry).append(i)

                done, _ = wait(set(live), return_when=FIRST_COMPLETED)
                for f in done:
                    collect(f)
                if retry or isolated:  # the pool is broken: collect the other in-flight trials too
                    for f in list(live):
                        collect(f)
                    break
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
        for i in isolated:  # took a worker down twice: run it alone in a fresh process
            with ProcessPoolExecutor(1, mp_context=ctx, initializer=_worker_init) as solo:
                try:
                    on_result(solo.submit(execute_trial, *args(i)).result())
                except BrokenProcessPool:
                    on_result(_died(i, trial_seed(cfg.seed, i),
                                    f"worker process died while running trial {i} alone (it was in flight in "
                                    f"{crashes[i]} earlier pool crashes): a crash in native code or an "
                                    "out-of-memory kill"))
        queue = sorted(retry) + queue


def _run_dask(cfg: CampaignConfig, pending: list[int], scheduler: str, on_result: Callable[[dict], None]) -> None:
    try:
        from distributed import Client, as_completed
    except ImportError as exc:  # pragma: no cover
        raise RuntimeError("--scheduler needs the 'distributed' package (pip install 'dask[distributed]')") from exc
    tag = config_hash(cfg.identity())[:10]
    with Client(scheduler, timeout="30s") as client:
        preset_f = client.scatter(cfg.preset, broadcast=True, hash=False)
        futs = {}
        for i in pending:
            f = client.submit(execute_trial, cfg.trial_fn, preset_f, i, trial_seed(cfg.seed, i), cfg.method,
                              cfg.mode, cfg.frames, key=f"stereonav-trial-{tag}-{i}", pure=False)
            futs[f] = i
        try:
            for f in as_completed(list(futs)):
                i = futs[f]
                try:
                    res = f.result()
                except Exception:  # noqa: BLE001 - e.g. KilledWorker: the task, not the trial, failed
                    res = _died(i, trial_seed(cfg.seed, i), "task failed on the Dask cluster:\n" + traceback.format_exc())
                on_result(res)
        finally:
            client.cancel(list(futs))


def run_campaign(cfg: CampaignConfig, out_dir: str | Path, *, workers: int = 1, scheduler: str | None = None,
                 progress: bool = True, report: bool = True, retry_errors: bool = False,
                 log: Callable[[str], None] | None = None) -> CampaignResult:
    """Run (or resume) a campaign into ``out_dir``; see the module docstring."""
    from .kinds import campaign_kind, resolve
    from .summary import timing_summary

    kind = campaign_kind(cfg.preset)
    build_summary = resolve(kind.summary)
    log = log or (lambda msg: print(msg, file=sys.stderr))
    out = Path(out_dir)
    ident = cfg.identity()
    chash = config_hash(ident)
    t_start = time.perf_counter()
    with CampaignStore(out) as store:
        new = store.bind_config(ident, chash)
        if retry_errors:
            n = store.delete_errors(below=cfg.trials)
            if n:
                log(f"re-running {n} error trial(s)")
        done = store.done_indices()
        pending = [i for i in range(cfg.trials) if i not in done]
        skipped = cfg.trials - len(pending)
        if not new:
            log(f"resuming campaign in {out}: {skipped} of {cfg.trials} trials already stored, {len(pending)} to run")
        n_err0 = sum(1 for r in store.iter_trials(below=cfg.trials, with_arrays=False) if r["status"] == "error")
        bar = _Progress(cfg.trials, skipped, progress, n_err0)
        ran = {"n": 0, "pairs": 0, "trial_s": 0.0}

        def on_result(res: dict) -> None:
            _commit(store, res)
            ran["n"] += 1
            ran["trial_s"] += res["elapsed_s"] or 0.0
            if res["arrays"] is not None and "status" in res["arrays"]:
                ran["pairs"] += int(np.asarray(res["arrays"]["status"]).size)
            bar.update(res["status"])

        try:
            if pending:
                if scheduler:
                    _run_dask(cfg, pending, scheduler, on_result)
                elif workers <= 1:
                    _worker_init()
                    for i in pending:
                        on_result(execute_trial(cfg.trial_fn, cfg.preset, i, trial_seed(cfg.seed, i), cfg.method,
                                                cfg.mode, cfg.frames))
                else:
                    _run_local_pool(cfg, pending, workers, on_result)
        except KeyboardInterrupt:
            bar.close()
            log(f"interrupted: {store.count()} trials are stored in {store.path}; run the same command to resume")
            raise
        bar.close()
        t_trials = time.perf_counter() - t_start
        summary = build_summary(store, cfg, chash)
        write_json(out / "summary.json", summary)
        report_path = None
        t_rep = time.perf_counter()
        if report:
            report_path = resolve(kind.report)(out, store, cfg, summary)
        timing = timing_summary(store, cfg, wall_s=t_trials, report_s=time.perf_counter() - t_rep, ran=ran,
                                workers=workers, scheduler=scheduler)
        write_json(out / "timing.json", timing)
    return CampaignResult(out, summary, timing, report_path, ran["n"], skipped)
