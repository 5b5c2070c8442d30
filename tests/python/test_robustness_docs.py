"""docs/robustness.md and the C++ catalogue name the same cases (no undocumented or untested case)."""
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _names(path: Path, pattern: str) -> set[str]:
    return set(re.findall(pattern, path.read_text(), flags=re.MULTILINE))


def test_every_catalogue_case_is_documented_and_tested():
    # The cases (issue 10) live in tests/cpp/test_bad_input_*.cpp: the core's entry points, the
    # filter and mono pose, the packet interface.
    files = sorted((ROOT / "tests/cpp").glob("test_bad_input_*.cpp"))
    assert {f.name for f in files} >= {"test_bad_input_catalogue.cpp", "test_bad_input_filter_mono.cpp",
                                       "test_bad_input_packets.cpp"}
    tested = set()
    for f in files:
        tested |= _names(f, r"^TEST\(BadInput, (\w+)\)")
    documented = _names(ROOT / "docs/robustness.md", r"^\| `(\w+)` \|")
    cm = (ROOT / "tests/fuzz/CMakeLists.txt").read_text()
    harnesses = re.search(r"set\(STEREONAV_FUZZ_HARNESSES ([^)]*)\)", cm).group(1).split()
    documented -= set(harnesses)  # the fuzzing table's harness rows
    assert len(tested) >= 75
    assert {n for n in tested if n.startswith("Filter")} and {n for n in tested if n.startswith("Mono")}
    assert {n for n in tested if n.startswith("Packet")} >= {
        "PacketTooShortForItsApid", "PacketTooLongForItsApid", "PacketLengthFieldBeyondTheBuffer", "PacketBadCrc",
        "PacketUnknownApid", "PacketTruncatedStream", "PacketOversize", "PacketGarbageBetweenPackets",
        "PacketFrameBeforeConfigure", "PacketConfigureOutOfRange", "PacketFrameTimeBackwards", "PacketFrameZeroRows"}
    assert tested == documented, (tested - documented, documented - tested)


def test_every_fuzz_harness_is_built_and_documented():
    cm = (ROOT / "tests/fuzz/CMakeLists.txt").read_text()
    harnesses = re.search(r"set\(STEREONAV_FUZZ_HARNESSES ([^)]*)\)", cm).group(1).split()
    doc = (ROOT / "docs/robustness.md").read_text()
    for h in harnesses:
        assert (ROOT / f"tests/fuzz/fuzz_{h}.cpp").exists()
        assert any((ROOT / f"tests/fuzz/corpus/{h}").iterdir()), f"empty seed corpus for {h}"
        assert f"| `{h}` |" in doc
