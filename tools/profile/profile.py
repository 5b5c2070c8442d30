#!/usr/bin/env python3
"""The profile table of the flight pipeline (issue 9, item 4), written to docs/profile.md.

One command (also `make profile`):

    .venv/bin/python tools/profile/profile.py    # ~5 min on 2 shared cores, plus the builds
                                                 # and one download of valgrind:arm64

builds what it needs (a Release build of the stage driver for the host and for aarch64, the
qemu instruction-count plugin with the host C compiler, the Cortex-M7 build), then for each
stage of a frame pair (triangulation, RANSAC, refinement, tracker, filter, and the whole
estimator call), each method (fast, paper) and each range of the debris preset:

* counts guest instructions on the host with valgrind callgrind (collection toggled by the
  driver's marker functions, `--collect-atstart=no`);
* counts guest instructions on aarch64 with qemu-aarch64 and the project's plugin
  (tools/profile/qemu_insn_plugin.c), which counts between the same markers;
* counts the whole estimator call (and triangulation) on aarch64 with callgrind too: Debian's
  valgrind for arm64, downloaded once by `apt-get download valgrind:arm64` with private package
  lists and unpacked into build/valgrind-arm64 (not installed; the system's dpkg configuration is
  not touched), run under qemu-aarch64 (`--no-callgrind-aarch64` skips it);
* reads the Cortex-M7 code size (text/data/bss of each object of the core, arm-none-eabi-size)
  and the worst stack depth of each stage's entry function (the call graph from
  -fcallgraph-info=su with each function's frame from -fstack-usage, summed along the deepest
  path);

and writes the tables to docs/profile.md. Counts are per frame pair (region count / pairs) and
deterministic up to an instruction or two per stage and run (same seeds, same binaries; the stage
timers' min / max updates branch on the cycle counter's value).

The stage list is data (STAGES below): a stage whose flight code does not exist is shown as "not
built" (the driver's kStages entry says so, tools/profile/stage_instructions.cpp). The filter row
is one FILTER-mode frame of the paper 002 filter (predict over 1 s, bearing and stereo update) on
the formation-flying-close geometry (100 m), run once per frame pair by the same driver.

`--quick` is the check mode used by tests/python/test_profile.py: one small stage, a few pairs,
host and aarch64, JSON on stdout, no docs written.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PROFILE_DIR = ROOT / "tools" / "profile"
DRIVER = "stereonav_profile_stages"
AARCH64_SYSROOT = "/usr/aarch64-linux-gnu"


@dataclass(frozen=True)
class Stage:
    name: str            # the driver's stage name (tools/profile/stage_instructions.cpp, kStages)
    label: str           # row label in the table
    m7_object: str | None  # object of the core whose size the row shows (None: no object)
    m7_entry: str | None   # pattern of the mangled name of the stage's entry function (stack depth)


# The table's rows, in pipeline order. Adding a stage = one entry here (and its driver entry).
STAGES = [
    Stage("triangulation", "triangulation (both frames, with covariance)", "triangulation.cpp",
          r"MotionEstimatorIfE7prepare"),
    Stage("ransac", "RANSAC (prior weights, hypotheses, scoring, LO)", "motion_estimator.cpp",
          r"MotionEstimatorIfE8estimate"),
    Stage("refinement", "refinement (DE on eq 13 / profile Gauss-Newton)", "motion_estimator.cpp",
          r"MotionEstimatorIfE8estimate"),
    Stage("tracker", "tracker (MotionTracker::update)", "motion_tracker.cpp",
          r"MotionTrackerIfE6update"),
    Stage("filter", "filter (paper 002: predict + bearing + stereo update)", "relative_nav_filter.cpp",
          r"RelativeNavFilterIfE(7predict|14update_bearing|13update_stereo)E"),
    Stage("estimate", "whole estimator call (= per frame pair, issue 3)", "motion_estimator.cpp",
          r"MotionEstimatorIfE8estimate"),
]
METHODS = ["fast", "paper"]
# Issue 3's goals, callgrind instructions per frame pair (60 landmarks, w = 0.75).
GOALS = {("estimate", "fast"): (100_000, "100 k"), ("estimate", "paper"): (4_000_000, "4 M")}


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def run(cmd: list[str], **kw) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, check=True, text=True, capture_output=True, **kw)


def tool(name: str) -> str:
    path = shutil.which(name)
    if path is None:
        raise SystemExit(f"profile: '{name}' not found; run `make setup` (tools/apt-packages.txt installs it)")
    return path


def cmake_exe() -> str:
    venv = ROOT / ".venv" / "bin" / "cmake"
    return str(venv) if venv.exists() else tool("cmake")


def ninja_args() -> list[str]:
    ninja = ROOT / ".venv" / "bin" / "ninja"
    if ninja.exists():
        return ["-G", "Ninja", f"-DCMAKE_MAKE_PROGRAM={ninja}"]
    return ["-G", "Ninja"] if shutil.which("ninja") else []


def rel(p: Path) -> str:
    p = Path(p).resolve()
    return str(p.relative_to(ROOT)) if p.is_relative_to(ROOT) else str(p)


def build(build_dir: Path, targets: list[str], extra: list[str], jobs: int) -> None:
    """Configure (once) and build `targets` in build_dir."""
    if not (build_dir / "CMakeCache.txt").exists():
        log(f"profile: configuring {rel(build_dir)}")
        run([cmake_exe(), "-S", str(ROOT), "-B", str(build_dir), *ninja_args(), *extra])
    log(f"profile: building {' '.join(targets)} in {rel(build_dir)}")
    subprocess.run([cmake_exe(), "--build", str(build_dir), "-j", str(jobs), "--target", *targets], check=True,
                   stdout=subprocess.DEVNULL)


def build_drivers(args) -> tuple[Path, Path]:
    common = ["-DCMAKE_BUILD_TYPE=Release", "-DSTEREONAV_BUILD_TESTS=OFF"]
    host = Path(args.host_build).resolve()
    a64 = Path(args.aarch64_build).resolve()
    build(host, [DRIVER], common, args.jobs)
    build(a64, [DRIVER], common + [f"-DCMAKE_TOOLCHAIN_FILE={ROOT}/cmake/toolchains/aarch64-linux-gnu.cmake"],
          args.jobs)
    return host / "tools" / "bench" / DRIVER, a64 / "tools" / "bench" / DRIVER


def build_plugin(out_dir: Path) -> Path:
    """The qemu plugin, compiled with the host C compiler (rebuilt when its source is newer)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    lib = out_dir / "libstereonav_insn.so"
    srcs = [PROFILE_DIR / "qemu_insn_plugin.c", PROFILE_DIR / "qemu_plugin_api.h"]
    if not lib.exists() or any(s.stat().st_mtime > lib.stat().st_mtime for s in srcs):
        cc = os.environ.get("CC", "cc")
        run([cc, "-O2", "-std=c11", "-Wall", "-Wextra", "-Werror", "-shared", "-fPIC", "-fvisibility=hidden",
             "-o", str(lib), str(srcs[0])])
    return lib


def callgrind_count(driver: Path, argv: list[str], workdir: Path) -> int:
    """Instructions executed between the driver's markers on the host, by callgrind."""
    out = workdir / "callgrind.out"
    run([tool("valgrind"), "--tool=callgrind", "--collect-atstart=no", f"--callgrind-out-file={out}",
         str(driver), *argv])
    text = out.read_text()
    m = re.search(r"^(?:totals|summary):\s+(\d+)", text, re.M)
    if m is None:
        raise RuntimeError(f"no totals in {out}")
    out.unlink()
    return int(m.group(1))


def qemu_count(plugin: Path, driver: Path, argv: list[str], workdir: Path) -> tuple[int, int]:
    """(instructions between the markers, number of marked regions) on aarch64, by the plugin."""
    out = workdir / "qemu_insn.txt"
    run([tool("qemu-aarch64"), "-L", AARCH64_SYSROOT, "-plugin", f"{plugin},out={out}", str(driver), *argv])
    m = re.search(r"insns_region=(\d+) regions=(\d+) insns_total=(\d+)", out.read_text())
    if m is None:
        raise RuntimeError(f"plugin output not understood: {out.read_text()!r}")
    out.unlink()
    return int(m.group(1)), int(m.group(2))


def driver_argv(method: str, range_m: float, pairs: int, landmarks: int, w: float, stage: str) -> list[str]:
    return [method, f"{range_m:g}", f"{w:g}", str(pairs), str(landmarks), stage]


def stage_built(driver: Path, stage: str) -> bool:
    """The driver answers exit 4 for a stage whose flight code is not in this build."""
    r = subprocess.run([str(driver), "fast", "20", "0.75", "1", "10", stage], capture_output=True, text=True)
    if r.returncode == 4:
        return False
    if r.returncode != 0:
        raise RuntimeError(f"{driver} {stage}: exit {r.returncode}: {r.stderr}")
    return True


def measure(args, host_drv: Path, a64_drv: Path, plugin: Path, stages, methods, ranges) -> list[dict]:
    rows = []
    jobs = [(s, m, r) for s in stages for m in methods for r in ranges]
    built = {s.name: stage_built(host_drv, s.name) for s in stages}
    with tempfile.TemporaryDirectory(prefix="stereonav-profile-") as tmp:
        work = Path(tmp)
        t0 = time.monotonic()
        for k, (stage, method, range_m) in enumerate(jobs, 1):
            row = {"stage": stage.name, "method": method, "range_m": range_m, "built": built[stage.name]}
            if built[stage.name]:
                pairs = args.pairs_paper if method == "paper" else args.pairs_fast
                argv = driver_argv(method, range_m, pairs, args.landmarks, args.w, stage.name)
                host = callgrind_count(host_drv, argv, work)
                a64, regions = qemu_count(plugin, a64_drv, argv, work)
                row.update(pairs=pairs, regions=regions, host_total=host, aarch64_total=a64,
                           host_per_pair=host / pairs, aarch64_per_pair=a64 / pairs)
            rows.append(row)
            el = time.monotonic() - t0
            eta = el / k * (len(jobs) - k)
            bar = "#" * (20 * k // len(jobs))
            log(f"profile: [{bar:<20}] {k}/{len(jobs)} {stage.name:<13} {method:<5} {range_m:g} m"
                f"  {el:5.0f} s elapsed, ~{eta:4.0f} s left")
            print(json.dumps(row), flush=True)
    return rows


# ---- callgrind on aarch64 ----------------------------------------------------------------------
# Debian's valgrind for arm64 runs under qemu-aarch64 (user mode): its callgrind counts the
# aarch64 driver between the same markers (client requests; tools/bench/CMakeLists.txt gives the
# cross build valgrind's headers). The package is downloaded and unpacked into the build tree, not
# installed. Issue 3 names callgrind instructions as its measure; this gives that measure on the
# flight instruction set too. The rows it counts (the ones issue 3 judges, and triangulation, a
# stage whose instruction path does not depend on the arithmetic's last bits):
CALLGRIND_A64_ROWS = [("triangulation", "fast"), ("estimate", "fast"), ("estimate", "paper")]


def ensure_valgrind_arm64(root: Path) -> Path | str:
    """The unpacked valgrind:arm64 under `root` (downloaded once), or why not.

    apt-get downloads the package with a private state directory next to `root` (the arm64
    package lists of the system's own sources, verified by their keys), so the system's dpkg
    configuration is not touched and nothing is installed."""
    tool_bin = root / "usr" / "libexec" / "valgrind" / "callgrind-arm64-linux"
    if tool_bin.is_file():
        return root
    if shutil.which("apt-get") is None or shutil.which("dpkg-deb") is None:
        return "needs apt-get and dpkg-deb (Debian)"
    work = root.parent / (root.name + "-apt")
    for d in (work / "state" / "lists" / "partial", work / "cache" / "archives" / "partial", work / "deb"):
        d.mkdir(parents=True, exist_ok=True)
    opts = ["-q", "-o", "APT::Architecture=arm64", "-o", "APT::Architectures=arm64",
            "-o", f"Dir::State={work / 'state'}", "-o", "Dir::State::status=/dev/null",
            "-o", f"Dir::Cache={work / 'cache'}", "-o", "Debug::NoLocking=1",
            "-o", "Acquire::Retries=0", "-o", "Acquire::http::Timeout=20"]
    log("profile: downloading valgrind:arm64 (private apt lists; nothing is installed)")
    for verb in (["update"], ["download", "valgrind:arm64"]):
        try:
            r = subprocess.run(["apt-get", *opts, *verb], cwd=work / "deb", capture_output=True, text=True,
                               timeout=300)
        except subprocess.TimeoutExpired:
            return f"apt-get {' '.join(verb)} timed out"
        if r.returncode != 0:
            last = ((r.stderr or r.stdout).strip().splitlines() or [""])[-1]
            return f"apt-get {' '.join(verb)} failed: {last}"
    debs = sorted((work / "deb").glob("valgrind_*_arm64.deb"))
    if not debs:
        return "apt-get download gave no valgrind_*_arm64.deb"
    root.mkdir(parents=True, exist_ok=True)
    r = subprocess.run(["dpkg-deb", "-x", str(debs[-1]), str(root)], capture_output=True, text=True)
    if r.returncode != 0:
        return f"dpkg-deb -x failed: {r.stderr.strip()}"
    return root if tool_bin.is_file() else "the package has no callgrind-arm64-linux"


def callgrind_a64_count(vg_root: Path, driver: Path, argv: list[str], workdir: Path) -> int:
    """Instructions executed between the aarch64 driver's markers, by valgrind-arm64's callgrind."""
    out = workdir / "callgrind-a64.out"
    libexec = vg_root / "usr" / "libexec" / "valgrind"
    env = dict(os.environ, VALGRIND_LIB=str(libexec), VALGRIND_LAUNCHER=str(vg_root / "usr" / "bin" / "valgrind"))
    # the tool binary itself (the launcher would exec it, which qemu-user cannot without binfmt)
    run([tool("qemu-aarch64"), "-L", AARCH64_SYSROOT, str(libexec / "callgrind-arm64-linux"), "--tool=callgrind",
         "--collect-atstart=no", f"--callgrind-out-file={out}", str(driver), *argv], env=env)
    m = re.search(r"^(?:totals|summary):\s+(\d+)", out.read_text(), re.M)
    if m is None:
        raise RuntimeError(f"no totals in {out}")
    out.unlink()
    return int(m.group(1))


def measure_callgrind_a64(args, a64_drv: Path, ranges) -> list[dict] | str:
    """Callgrind's counts on aarch64 for CALLGRIND_A64_ROWS, or why they were not measured."""
    vg = ensure_valgrind_arm64(Path(args.valgrind_arm64_dir).resolve())
    if isinstance(vg, str):
        log(f"profile: callgrind on aarch64 skipped: {vg}")
        return vg
    rows = []
    with tempfile.TemporaryDirectory(prefix="stereonav-profile-") as tmp:
        jobs = [(s, m, r) for s, m in CALLGRIND_A64_ROWS for r in ranges]
        t0 = time.monotonic()
        for k, (stage, method, range_m) in enumerate(jobs, 1):
            pairs = args.pairs_paper if method == "paper" else args.pairs_fast
            argv = driver_argv(method, range_m, pairs, args.landmarks, args.w, stage)
            try:
                n = callgrind_a64_count(vg, a64_drv, argv, Path(tmp))
            except (subprocess.CalledProcessError, RuntimeError, OSError) as e:
                log(f"profile: callgrind on aarch64 failed: {e}")
                return f"callgrind for arm64 failed ({type(e).__name__})"
            if n == 0:  # the driver was built without valgrind's headers: no client requests
                return ("the aarch64 driver has no client requests "
                        "(valgrind's headers were missing when it was configured)")
            rows.append({"stage": stage, "method": method, "range_m": range_m, "pairs": pairs,
                         "aarch64_callgrind_total": n, "aarch64_callgrind_per_pair": n / pairs})
            log(f"profile: callgrind on aarch64 {k}/{len(jobs)} {stage} {method} {range_m:g} m"
                f"  {time.monotonic() - t0:4.0f} s")
    return rows


# ---- Cortex-M7: size and stack -----------------------------------------------------------------

def m7_build(args) -> Path:
    d = Path(args.m7_build).resolve()
    build(d, ["stereonav_m7_link_test"],
          ["-DCMAKE_BUILD_TYPE=MinSizeRel", f"-DCMAKE_TOOLCHAIN_FILE={ROOT}/cmake/toolchains/cortex-m7.cmake"],
          args.jobs)
    return d


def m7_sizes(build_dir: Path) -> dict[str, tuple[int, int, int]]:
    """text/data/bss per object of the core archive, plus '(core)' and '(image)' totals."""
    size = tool("arm-none-eabi-size")
    lib = next(build_dir.rglob("libstereonav_core.a"))
    out = run([size, "-t", str(lib)]).stdout
    sizes: dict[str, tuple[int, int, int]] = {}
    for line in out.splitlines()[1:]:
        f = line.split()
        if len(f) >= 6 and f[0].isdigit():
            name = f[5]
            key = "(core)" if "TOTALS" in line else re.sub(r"\.(o|obj)$", "", Path(name).name)
            sizes[key] = (int(f[0]), int(f[1]), int(f[2]))
    img = next(build_dir.rglob("stereonav_m7_link_test.elf"))
    f = run([size, str(img)]).stdout.splitlines()[1].split()
    sizes["(image)"] = (int(f[0]), int(f[1]), int(f[2]))
    return sizes


_NODE = re.compile(r'node: \{ title: "([^"]+)" label: "([^"]*)"')
_EDGE = re.compile(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"')


def _symbol(title: str) -> str:
    """GCC names a node "FILE:SYMBOL" where the definition is weak or TU-local (template
    instantiations, inline and static functions) and "SYMBOL" at a call from another file; both are
    one function after the link (the ODR; for TU-local namesakes the larger frame is kept)."""
    return title.rsplit(":", 1)[-1]


def m7_callgraph(build_dir: Path):
    """Frames (bytes, qualifier, demangled label) and call edges from the .ci files of the M7 build."""
    frames: dict[str, tuple[int, str]] = {}
    labels: dict[str, str] = {}
    edges: dict[str, set[str]] = {}
    cis = list((build_dir / "flight").rglob("*.ci"))  # not CMake's compiler-identification files
    if not cis:
        raise RuntimeError(f"no .ci files under {build_dir}: is -fcallgraph-info=su in the M7 toolchain?")
    for ci in cis:
        text = ci.read_text(errors="replace")
        for title, label in _NODE.findall(text):
            title = _symbol(title)
            parts = label.split("\\n")
            labels.setdefault(title, parts[0])
            m = re.match(r"(\d+) bytes \((\w+(?:,\w+)*)\)", parts[-1]) if len(parts) >= 3 else None
            if m and int(m.group(1)) >= frames.get(title, (-1, ""))[0]:
                frames[title] = (int(m.group(1)), m.group(2))
        for a, b in _EDGE.findall(text):
            edges.setdefault(_symbol(a), set()).add(_symbol(b))
    return frames, labels, edges


def worst_stack(root: str, frames, edges) -> tuple[int, bool, list[str], bool]:
    """Deepest stack from `root`: (bytes, all frames static, path, external callees reached).
    Iterative post-order (no recursion); a cycle would be recursion, which the rules forbid."""
    best: dict[str, tuple[int, list[str]]] = {}
    dynamic = False
    external = False
    state: dict[str, int] = {}
    stack = [(root, 0)]
    while stack:
        node, i = stack.pop()
        succ = sorted(edges.get(node, ()))
        if i == 0:
            if state.get(node) == 1:
                raise RuntimeError(f"call cycle through {node}: recursion")
            state[node] = 1
        if i < len(succ):
            stack.append((node, i + 1))
            child = succ[i]
            if state.get(child) != 2:
                stack.append((child, 0))
            continue
        size, qual = frames.get(node, (0, "external"))
        if qual == "external":
            external = True
        elif qual != "static":
            dynamic = True
        deepest = max((best[c] for c in succ), key=lambda t: t[0], default=(0, []))
        best[node] = (size + deepest[0], [node] + deepest[1])
        state[node] = 2
    total, path = best[root]
    return total, not dynamic, path, external


def m7_stack_for(pattern: str, frames, labels, edges) -> tuple[int, bool] | None:
    roots = [t for t in frames if re.search(pattern, t)]
    if not roots:
        return None
    res = [worst_stack(r, frames, edges) for r in roots]
    worst = max(res, key=lambda t: t[0])
    return worst[0], worst[1]


def m7_report(args) -> dict:
    d = m7_build(args)
    sizes = m7_sizes(d)
    frames, labels, edges = m7_callgraph(d)
    stacks = {}
    for s in STAGES:
        if s.m7_entry:
            stacks[s.name] = m7_stack_for(s.m7_entry, frames, labels, edges)
    stacks["(image)"] = m7_stack_for(r"^main$", frames, labels, edges)
    largest = max(frames.items(), key=lambda kv: kv[1][0])
    return {"sizes": sizes, "stacks": stacks, "largest_frame": (short_name(labels.get(largest[0], largest[0])),
                                                               largest[1][0])}


def short_name(label: str) -> str:
    """'R ns::C<S>::f(args) [with S = float]' -> 'ns::C<S>::f [with S = float]'."""
    m = re.match(r"(?:.*\s)?([\w:<>,~ ]+?)\(.*\)\s*(?:const)?\s*(\[with [^\]]*\])?$", label)
    return f"{m.group(1)} {m.group(2) or ''}".strip() if m else label


# ---- the table ---------------------------------------------------------------------------------

def fmt_count(x: float) -> str:
    if x >= 1e6:
        return f"{x / 1e6:.2f} M"
    if x >= 1e3:
        return f"{x / 1e3:.1f} k"
    return f"{x:.0f}"


def versions() -> dict:
    def first(cmd):
        try:
            return run(cmd).stdout.splitlines()[0].strip()
        except (OSError, subprocess.CalledProcessError):
            return "?"
    try:
        commit = run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"]).stdout.strip()
        dirty = run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no", "--", ".",
                     ":!docs/profile.md"]).stdout.strip()
        commit += " (+ uncommitted changes)" if dirty else ""
    except (OSError, subprocess.CalledProcessError):
        commit = "?"
    return {"valgrind": first(["valgrind", "--version"]), "qemu": first(["qemu-aarch64", "--version"]),
            "gcc": first(["gcc", "--version"]), "aarch64-gcc": first(["aarch64-linux-gnu-gcc", "--version"]),
            "arm-none-eabi-gcc": first(["arm-none-eabi-gcc", "--version"]), "commit": commit}


def goal_cell(stage: str, method: str, host: list[float], a64: list[float], both: str) -> str:
    """Issue 3's verdict on per-pair counts (every range) on each instruction set, or "—"."""
    goal = GOALS.get((stage, method))
    if goal is None:
        return "—"
    met_h = all(x <= goal[0] for x in host)
    met_a = all(x <= goal[0] for x in a64)
    verdict = (both if met_h and met_a else "met on aarch64, not on x86-64" if met_a
               else "met on x86-64, not on aarch64" if met_h else "not met")
    return f"≤ {goal[1]}: {verdict}"


def callgrind_a64_section(rows: list[dict], cg64: list[dict] | str, ranges: list[float]) -> str:
    """The "callgrind on both instruction sets" table, or why it is missing."""
    if isinstance(cg64, str):
        return (f"Not measured on this run: {cg64}. With it, `make profile` adds the rows issue 3 judges "
                "counted by callgrind on aarch64 too (valgrind for arm64 under qemu-aarch64).")
    by = {(r["stage"], r["method"], r["range_m"]): r for r in rows}
    cg = {(r["stage"], r["method"], r["range_m"]): r for r in cg64}
    rng_h = [f"{r:g} m" for r in ranges]
    head = (["stage", "method"] + [f"x86-64 callgrind {h}" for h in rng_h]
            + [f"aarch64 callgrind {h}" for h in rng_h] + [f"aarch64 plugin {h}" for h in rng_h]
            + ["callgrind − plugin, aarch64 (per region)", "goal (issue 3)"])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    label = {s.name: s.label for s in STAGES}
    for stage, method in CALLGRIND_A64_ROWS:
        main = [by.get((stage, method, r)) for r in ranges]
        c = [cg.get((stage, method, r)) for r in ranges]
        if not all(m and m["built"] and m["regions"] and m["aarch64_total"] for m in main) or not all(c):
            continue
        cells = [label[stage], method]
        cells += [fmt_count(m["host_per_pair"]) for m in main]
        cells += [fmt_count(x["aarch64_callgrind_per_pair"]) for x in c]
        cells += [fmt_count(m["aarch64_per_pair"]) for m in main]
        diffs = [(x["aarch64_callgrind_total"] - m["aarch64_total"]) / m["regions"] for x, m in zip(c, main)]
        rel_d = [(x["aarch64_callgrind_total"] - m["aarch64_total"]) / m["aarch64_total"] for x, m in zip(c, main)]
        cells.append(" / ".join(f"{d:+.0f} ({100 * q:+.2f} %)".replace("-", "−") for d, q in zip(diffs, rel_d)))
        cells.append(goal_cell(stage, method, [m["host_per_pair"] for m in main],
                               [x["aarch64_callgrind_per_pair"] for x in c], "met on both"))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_markdown(path: Path, rows: list[dict], m7: dict, args, ranges: list[float],
                   cg64: list[dict] | str = "not requested") -> None:
    by = {(r["stage"], r["method"], r["range_m"]): r for r in rows}
    rng_h = [f"{r:g} m" for r in ranges]
    head = (["stage", "method"] + [f"x86-64 {h}" for h in rng_h] + [f"aarch64 {h}" for h in rng_h]
            + [f"aarch64 / x86-64 ({' / '.join(rng_h)})", "goal (issue 3)", "M7 text / data / bss (B)", "M7 worst stack (B)"])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    sizes, stacks = m7["sizes"], m7["stacks"]
    for s in STAGES:
        for mi, method in enumerate(METHODS):
            cells = [s.label if mi == 0 else "″", method]
            rs = [by.get((s.name, method, r)) for r in ranges]
            if not all(r and r["built"] for r in rs):
                cells += ["not built"] * (2 * len(ranges)) + ["—", "—"]
            else:
                cells += [fmt_count(r["host_per_pair"]) for r in rs]
                cells += [fmt_count(r["aarch64_per_pair"]) for r in rs]
                ratios = [r["aarch64_per_pair"] / r["host_per_pair"] for r in rs]
                cells.append(" / ".join(f"{x:.2f}" for x in ratios))
                cells.append(goal_cell(s.name, method, [r["host_per_pair"] for r in rs],
                                       [r["aarch64_per_pair"] for r in rs], "met"))
            if mi == 0 and s.m7_object and s.m7_object in sizes:
                t, d, b = sizes[s.m7_object]
                cells.append(f"{t} / {d} / {b} (`{s.m7_object}`)")
            else:
                cells.append("″" if mi > 0 and s.m7_object else ("not built" if s.m7_object is None else "—"))
            st = stacks.get(s.name)
            if mi == 0 and st:
                cells.append(f"{st[0]}" + ("" if st[1] else " (dynamic frames)"))
            else:
                cells.append("″" if mi > 0 and st else ("not built" if s.m7_entry is None else "—"))
            lines.append("| " + " | ".join(cells) + " |")
    n_cols = 2 + 2 * len(ranges) + 2
    for key, label in (("(core)", "flight core archive, all objects"), ("(image)", "M7 link-test image")):
        t, d, b = sizes[key]
        st = stacks.get("(image)") if key == "(image)" else None
        lines.append("| " + " | ".join([f"**{label}**", "—"] + ["—"] * (n_cols - 2)
                                       + [f"{t} / {d} / {b}", f"{st[0]}" if st else "—"]) + " |")
    v = versions()
    gaps = []
    for method in METHODS:
        for r_m in ranges:
            parts = [by.get((n, method, r_m)) for n in ("triangulation", "ransac", "refinement", "estimate")]
            if all(x and x["built"] for x in parts):
                for arch in ("host", "aarch64"):
                    whole = parts[3][f"{arch}_total"]
                    gaps.append(abs(whole - sum(x[f"{arch}_total"] for x in parts[:3])) / whole)
    closure = (f"The three estimator stages add up to the whole call within {100 * max(gaps):.2f} % (the rest is "
               "the input checks and the timers)." if gaps else "")
    pairs_note = f"{args.pairs_fast} pairs (fast), {args.pairs_paper} pairs (paper)"
    text = f"""# Profile of the flight pipeline

Generated by `tools/profile/profile.py` (`make profile`); do not edit by hand — rerun it.

Instructions per frame pair, by stage, on the host (x86-64, valgrind callgrind) and on aarch64
(qemu-aarch64 with the project's TCG plugin `tools/profile/qemu_insn_plugin.c`), and the Cortex-M7
code size and worst stack depth. Data: the debris preset's geometry (paper 000 Table 1 cylinder,
f = 6909 px, B = 0.3 m, tumble (0, 4, 4)°/s over 0.1 s; `tests/cpp/support/synthetic_pairs.hpp`),
{args.landmarks} landmarks plus outliers at w = {args.w:g} ({round(args.landmarks * (1 - args.w) / args.w)} rows), at the ranges in the column heads
(the preset starts at 83 m and closes in); {pairs_note}, seed 7; double precision, `-O3`
(CMake Release) on both; every setting at its default. A count is the total of all occurrences of
the stage divided by the number of pairs.

{chr(10).join(lines)}

How to read it:

* **Stages** are timed and marked inside `MotionEstimator::estimate` by
  `platform::StageTimer` (`flight/include/stereonav/platform/stage_profile.hpp`): triangulation =
  `prepare` (both frames triangulated, eq 9, and every point's covariance); RANSAC = prior weights,
  the bounded loop (hypotheses, MSAC scoring, LO steps); refinement = everything after the
  consensus (re-weighting, DE or profile Gauss–Newton rounds, covariance, report).
  "whole estimator call" brackets `estimate()` itself (issue 3's figure, comparable with
  `docs/results.md` section 4); it is the three stages plus the input checks. The tracker row is
  `MotionTracker::update`; it does not depend on the method beyond the increments it is fed.
* **filter**: one frame of the pipeline's FILTER mode, the paper 002 relative-navigation filter
  (`RelativeNavFilter`, `flight/include/stereonav/filter/`): `predict` over 1 s (eq 4, the chief
  carried by RK4), `update_bearing` (step 1, iterated EKF, 5 Gauss–Newton iterations at most) and
  `update_stereo` (step 2, the decorrelated depth) on the same pixels, timed with
  `StageTimer(…, Stage::kFilter)` in `tools/profile/stage_instructions.cpp`, on the
  formation-flying-close geometry (a target 100 m down the boresight, f = 125 mm / 7.4 µm,
  B = 1 m). It does not depend on the method, the range or the landmarks (one target point): the
  rows differ only because each run draws the filter's pixel noise after its own frame pairs
  (100 or 20 frames, and the bearing update's Gauss–Newton iterations vary with the noise). M7: `relative_nav_filter.cpp`, worst stack over the three entry
  functions.
* **x86-64** counts are callgrind's `Ir` between the driver's marker functions (client requests
  `CALLGRIND_TOGGLE_COLLECT`, run with `--collect-atstart=no`); **aarch64** counts are guest
  instructions executed between the entries of the same marker functions, counted per
  translation block by the plugin. Both are exact; from run to run a count moves by an
  instruction or two per stage (the stage timers' min / max updates branch on the cycle counter's
  value), nothing else. The two ISAs differ (AArch64 has three-operand instructions and fuses
  a·b + c into one FMADD at `-O3`; baseline x86-64 SSE2 has neither), so the ratio column is the
  cross-ISA instruction factor, not a speed ratio. {closure}
* **goal**: issue 3's bounds on instructions per pair (fast ≤ 100 k, paper ≤ 4 M), judged on each
  instruction set at every range of the table (this table's paper rows run the default DE
  settings, not paper-4M: `docs/results.md` section 4).
* **M7** (arm-none-eabi-gcc, `-Os`, float): text / data / bss of the core object that implements
  the stage (`arm-none-eabi-size`); RANSAC, refinement and the whole call share
  `motion_estimator.cpp`. Worst stack = the deepest call path from the stage's entry function
  (`prepare`, `estimate`, `update`; `main` for the image), summing each function's frame from
  `-fstack-usage` along the call graph of `-fcallgraph-info=su`. Calls into newlib (memcpy, libm)
  are outside the graph and not included (leaf routines of a few dozen bytes). Largest single
  frame: `{m7['largest_frame'][0]}`, {m7['largest_frame'][1]} B.

## Callgrind on both instruction sets

Issue 3 names callgrind instructions as its measure. The rows it judges (and triangulation), counted
by callgrind on both instruction sets: on x86-64 with the host's valgrind (the table above), on
aarch64 with Debian's valgrind for arm64 (`valgrind:arm64`, downloaded by `apt-get download` with
private package lists and unpacked into `build/valgrind-arm64`, not installed) run under
qemu-aarch64, on the same aarch64 driver and between the same markers as the plugin (valgrind's
client requests; the cross build gets valgrind's headers, `tools/bench/CMakeLists.txt`).

{callgrind_a64_section(rows, cg64, ranges)}

* **callgrind − plugin**: the plugin counts from the entry of the begin marker to the entry of the
  end marker, callgrind from the client request inside the one to the request inside the other, so a
  stage whose instructions do not depend on the arithmetic (triangulation) differs by the same few
  instructions in every region (to within the timers' instruction or two). The whole call differs by
  more, and not by a constant: valgrind's arm64 translation does not fuse AArch64's FMADD (it
  multiplies, rounds, then adds), so under callgrind the estimator computes in the rounding of an
  unfused build, and RANSAC and the refinement take slightly different paths. (Built with
  `-ffp-contract=off`, the driver's results under valgrind and under plain qemu agree to the printed
  digits; with the default contraction they do not.) The plugin's count is of the flight build's own
  execution; callgrind's is the same binary with unfused arithmetic.

Machine and tools: {v['gcc']}; {v['aarch64-gcc']}; {v['arm-none-eabi-gcc']}; {v['valgrind']};
{v['qemu']}; tree of commit {v['commit']}.

Regenerate: `make profile` (= `.venv/bin/python tools/profile/profile.py`; options:
`--ranges`, `--pairs-fast`, `--pairs-paper`, `--landmarks`, `--w`, `--no-callgrind-aarch64`,
`--valgrind-arm64-dir`; `--json FILE` keeps the raw counts). Build directories: `build/profile-host`,
`build/profile-aarch64`, `build/profile-m7`; valgrind for arm64 in `build/valgrind-arm64`.
"""
    path.write_text(text)


# ---- quick check (pytest) ----------------------------------------------------------------------

def quick(args) -> None:
    host_drv, a64_drv = Path(args.host_driver or ""), Path(args.aarch64_driver or "")
    if not (host_drv.is_file() and a64_drv.is_file()):
        host_drv, a64_drv = build_drivers(args)
    plugin = build_plugin(Path(args.plugin_dir))
    with tempfile.TemporaryDirectory(prefix="stereonav-profile-") as tmp:
        out = []
        for stage in args.quick_stages:
            argv = driver_argv("fast", 20, args.pairs_fast, args.landmarks, args.w, stage)
            host = callgrind_count(host_drv, argv, Path(tmp))
            a64, regions = qemu_count(plugin, a64_drv, argv, Path(tmp))
            out.append({"stage": stage, "pairs": args.pairs_fast, "regions": regions, "host_total": host,
                        "aarch64_total": a64})
    print(json.dumps(out))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--ranges", type=float, nargs="+", default=[20.0, 80.0], help="ranges [m] (default 20 80)")
    p.add_argument("--landmarks", type=int, default=60)
    p.add_argument("--w", type=float, default=0.75, help="inlier ratio")
    p.add_argument("--pairs-fast", type=int, default=100)
    p.add_argument("--pairs-paper", type=int, default=20)
    p.add_argument("--out", default=str(ROOT / "docs" / "profile.md"))
    p.add_argument("--json", help="also write the raw counts (JSON lines) here")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--host-build", default=str(ROOT / "build" / "profile-host"))
    p.add_argument("--aarch64-build", default=str(ROOT / "build" / "profile-aarch64"))
    p.add_argument("--m7-build", default=str(ROOT / "build" / "profile-m7"))
    p.add_argument("--plugin-dir", default=str(ROOT / "build" / "profile-plugin"))
    p.add_argument("--valgrind-arm64-dir", default=str(ROOT / "build" / "valgrind-arm64"),
                   help="where valgrind:arm64 is unpacked (downloaded there once)")
    p.add_argument("--no-callgrind-aarch64", dest="callgrind_aarch64", action="store_false",
                   help="skip the callgrind count on aarch64 (valgrind for arm64 under qemu)")
    p.add_argument("--quick", action="store_true", help="check mode: a few pairs of small stages, JSON only")
    p.add_argument("--quick-stages", nargs="+", default=["triangulation", "tracker"])
    p.add_argument("--host-driver", help="--quick: an already built host driver")
    p.add_argument("--aarch64-driver", help="--quick: an already built aarch64 driver")
    args = p.parse_args(argv)
    if args.landmarks < 3 or not 0 < args.w <= 1 or min(args.ranges) <= 1:
        p.error("need landmarks >= 3, 0 < w <= 1, ranges > 1 m")
    if args.quick:
        quick(args)
        return 0
    host_drv, a64_drv = build_drivers(args)
    plugin = build_plugin(Path(args.plugin_dir))
    m7 = m7_report(args)
    rows = measure(args, host_drv, a64_drv, plugin, STAGES, METHODS, args.ranges)
    if args.json:
        Path(args.json).write_text("".join(json.dumps(r) + "\n" for r in rows))
    cg64 = (measure_callgrind_a64(args, a64_drv, args.ranges) if args.callgrind_aarch64
            else "turned off (--no-callgrind-aarch64)")
    if args.json and not isinstance(cg64, str):
        with open(args.json, "a") as fh:
            fh.write("".join(json.dumps(r) + "\n" for r in cg64))
    write_markdown(Path(args.out), rows, m7, args, args.ranges, cg64)
    log(f"profile: wrote {rel(Path(args.out))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
