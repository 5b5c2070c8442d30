"""The profile tool (tools/profile): the qemu instruction-count plugin counts a loop of known length
exactly and the same regions as callgrind for arm64, the stage driver's markers bracket each stage
once per pair, host (callgrind) and aarch64 (plugin) counts of the same stage agree to an order of
magnitude, and the M7 stack-depth sum follows the deepest path. The full table (docs/profile.md,
`make profile`) is not run here."""
import importlib.util
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PROFILE = ROOT / "tools" / "profile"
SYSROOT = "/usr/aarch64-linux-gnu"

spec = importlib.util.spec_from_file_location("stereonav_profile_tool", PROFILE / "profile.py")
profile = importlib.util.module_from_spec(spec)
sys.modules[spec.name] = profile
spec.loader.exec_module(profile)

need_qemu = pytest.mark.skipif(
    not (shutil.which("qemu-aarch64") and shutil.which("aarch64-linux-gnu-gcc") and shutil.which("cc")),
    reason="needs qemu-user, g++-aarch64-linux-gnu and a host C compiler (tools/apt-packages.txt)")


@pytest.fixture(scope="module")
def plugin(tmp_path_factory):
    return profile.build_plugin(tmp_path_factory.mktemp("plugin"))


@pytest.fixture(scope="module")
def loop_program(tmp_path_factory):
    exe = tmp_path_factory.mktemp("guest") / "insn_check"
    subprocess.run(["aarch64-linux-gnu-gcc", "-O2", "-o", str(exe), str(PROFILE / "insn_check.c")], check=True)
    return exe


def _plugin_run(plugin, exe, args, tmp_path, extra=""):
    out = tmp_path / "count.txt"
    r = subprocess.run(["qemu-aarch64", "-L", SYSROOT, "-plugin", f"{plugin},out={out}{extra}", str(exe), *args],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    m = re.fullmatch(r"insns_region=(\d+) regions=(\d+) insns_total=(\d+)\n", out.read_text())
    assert m, out.read_text()
    return tuple(int(x) for x in m.groups())


@need_qemu
@pytest.mark.timeout(120)
def test_plugin_counts_a_loop_of_known_length_exactly(plugin, loop_program, tmp_path):
    # The guest runs SUBS + B.NE N times between the markers: 2 N instructions plus a constant.
    results = {n: _plugin_run(plugin, loop_program, [str(n)], tmp_path) for n in (1000, 20000, 300000)}
    offsets = {n: region - 2 * n for n, (region, _, _) in results.items()}
    assert len(set(offsets.values())) == 1, offsets       # linear in N, slope exactly 2
    assert 0 <= offsets[1000] < 16, offsets              # only the glue around the loop
    assert all(regions == 1 for _, regions, _ in results.values())
    # The whole-program count moves by the same 2 N, up to parsing one more digit of N per step
    # (strtoul, outside the region): a few instructions, not thousands.
    totals = [total - 2 * n for n, (_, _, total) in sorted(results.items())]
    assert all(0 <= b - a < 64 for a, b in zip(totals, totals[1:])), totals
    # Deterministic: a second run gives the same numbers.
    assert _plugin_run(plugin, loop_program, ["20000"], tmp_path) == results[20000]


@need_qemu
def test_plugin_marker_names_are_arguments(plugin, loop_program, tmp_path):
    # Markers that the program never calls: no region, but the total is still counted.
    region, regions, total = _plugin_run(plugin, loop_program, ["1000"], tmp_path,
                                         ",begin=no_such_symbol,end=stereonav_prof_end")
    assert (region, regions) == (0, 0) and total > 2000
    r = subprocess.run(["qemu-aarch64", "-L", SYSROOT, "-plugin", f"{plugin},bogus=1", str(loop_program)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode != 0 and "bad argument" in r.stderr


def _built(path: Path):
    return str(path) if path.is_file() else None


@need_qemu
@pytest.mark.skipif(not shutil.which("valgrind"), reason="needs valgrind")
@pytest.mark.timeout(900)
def test_stage_counts_host_and_aarch64_agree_in_magnitude():
    # Reuse the drivers of `make test-host` / `make test-aarch64` when they are built; otherwise
    # profile.py builds its own (Release) copies.
    host = _built(ROOT / "build" / "host" / "tools" / "bench" / "stereonav_profile_stages")
    a64 = _built(ROOT / "build" / "aarch64" / "tools" / "bench" / "stereonav_profile_stages")
    cmd = [sys.executable, str(PROFILE / "profile.py"), "--quick", "--pairs-fast", "3",
           "--quick-stages", "triangulation", "tracker"]
    if host and a64:
        cmd += ["--host-driver", host, "--aarch64-driver", a64]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True, timeout=900).stdout
    rows = {r["stage"]: r for r in json.loads(out.splitlines()[-1])}
    for stage, r in rows.items():
        assert r["regions"] == r["pairs"] == 3, r                 # one marked region per pair
        ratio = r["aarch64_total"] / r["host_total"]
        assert 0.25 < ratio < 4.0, (stage, r)                     # same work, two ISAs
    # Triangulating 2 x 80 rows with covariances costs far more than one tracker update.
    per_pair = {s: r["host_total"] / r["pairs"] for s, r in rows.items()}
    assert per_pair["triangulation"] > 80 * 2 * 20, per_pair
    assert per_pair["triangulation"] > per_pair["tracker"], per_pair


@need_qemu
@pytest.mark.timeout(600)
def test_plugin_and_callgrind_for_arm64_count_the_same_regions(plugin, tmp_path):
    # The plugin against an independent counter of the same instruction set: callgrind of
    # Debian's valgrind for arm64, run under qemu-aarch64, on the same aarch64 driver between the
    # same markers (profile.py, "callgrind on both instruction sets"). Triangulation's instruction
    # path does not depend on the arithmetic's last bits (valgrind does not fuse FMADD), so the
    # two counts differ by the markers' glue only: the same few instructions per region at any
    # number of pairs. (Each count of a run moves by an instruction or two from run to run: the
    # stage timers' min / max updates branch on the cycle counter's value.)
    a64 = ROOT / "build" / "aarch64" / "tools" / "bench" / "stereonav_profile_stages"
    headers = a64.parent / "valgrind-include" / "valgrind" / "callgrind.h"
    if not a64.is_file():
        pytest.skip("needs the aarch64 build of the stage driver (make test-aarch64)")
    if not headers.is_file() or a64.stat().st_mtime < headers.parent.stat().st_mtime:  # (copied at configure)
        pytest.skip("the aarch64 driver was built without valgrind's client-request headers")
    vg = profile.ensure_valgrind_arm64(ROOT / "build" / "valgrind-arm64")
    if isinstance(vg, str):
        pytest.skip(f"valgrind for arm64: {vg}")
    diff = {}
    for pairs in (2, 5):
        argv = profile.driver_argv("fast", 20, pairs, 60, 0.75, "triangulation")
        cg = profile.callgrind_a64_count(vg, a64, argv, tmp_path)
        pl, regions = profile.qemu_count(plugin, a64, argv, tmp_path)
        assert regions == pairs
        assert cg > 1000 * pairs, (cg, pl)          # callgrind counted the regions
        diff[pairs] = cg - pl
    assert 0 < diff[2] / 2 < 64, diff                     # a few instructions per region
    assert abs(diff[5] / 5 - diff[2] / 2) < 4, diff       # the same few at 2 and at 5 pairs


@need_qemu
@pytest.mark.timeout(300)
def test_plugin_counts_each_call_of_the_estimator_driver(plugin, tmp_path):
    # The driver of docs/results.md section 4 marks each estimate() call, so the plugin counts the
    # calls themselves on aarch64: one region per pair, the data made outside them.
    drv = ROOT / "build" / "aarch64" / "tools" / "bench" / "stereonav_bench_estimator"
    if not drv.is_file():
        pytest.skip("needs the aarch64 build of the estimator driver (make test-aarch64)")
    counts = {}
    for pairs in (2, 4):
        region, regions, total = _plugin_run(plugin, drv, ["fast", "20", "0.75", str(pairs), "60"], tmp_path)
        assert regions == pairs
        assert 20_000 * pairs < region < 0.9 * total, (region, total)   # estimate() only, not the data
        counts[pairs] = region
    assert counts[4] > counts[2]


def test_worst_stack_follows_the_deepest_path():
    # main(8) -> a(100) -> c(10);  main -> b(40) -> c;  b -> d(200, dynamic);  c -> memcpy (external)
    frames = {"main": (8, "static"), "a": (100, "static"), "b": (40, "static"), "c": (10, "static"),
              "d": (200, "dynamic,bounded")}
    edges = {"main": {"a", "b"}, "a": {"c"}, "b": {"c", "d"}, "c": {"memcpy"}}
    total, static, path, external = profile.worst_stack("main", frames, edges)
    assert total == 8 + 40 + 200 and path == ["main", "b", "d"]
    assert not static and external
    total_a, static_a, path_a, _ = profile.worst_stack("a", frames, edges)
    assert (total_a, static_a, path_a) == (110, True, ["a", "c", "memcpy"])
    with pytest.raises(RuntimeError, match="recursion"):
        profile.worst_stack("x", {"x": (1, "static"), "y": (1, "static")}, {"x": {"y"}, "y": {"x"}})


@pytest.mark.skipif(not shutil.which("arm-none-eabi-g++"), reason="needs gcc-arm-none-eabi")
def test_callgraph_reader_on_a_compiled_m7_file(tmp_path):
    # A program whose frames gcc reports: the reader must rebuild main -> f and sum their frames.
    obj_dir = tmp_path / "flight"  # where the reader looks in a build tree
    obj_dir.mkdir()
    src = obj_dir / "t.cpp"
    src.write_text("volatile int sink;\n"
                   "__attribute__((noinline)) void f(int x) { volatile int b[32]; b[x & 31] = x; sink = b[3]; }\n"
                   "int main() { volatile int a[8]; a[1] = 2; f(a[1]); return 0; }\n")
    subprocess.run(["arm-none-eabi-g++", "-mcpu=cortex-m7", "-mthumb", "-Os", "-fstack-usage",
                    "-fcallgraph-info=su", "-c", str(src), "-o", str(obj_dir / "t.o")], check=True, cwd=obj_dir)
    su = {line.split("\t")[0].split(":")[-1]: int(line.split("\t")[1])
          for line in (obj_dir / "t.su").read_text().splitlines()}
    frames, labels, edges = profile.m7_callgraph(tmp_path)
    mains = [t for t, lab in labels.items() if lab.startswith("int main(")]
    assert len(mains) == 1
    total, static, path, _ = profile.worst_stack(mains[0], frames, edges)
    assert total == su["int main()"] + su["void f(int)"] and static and len(path) == 2
    assert su["void f(int)"] >= 128  # the 32-int array is in f's frame
