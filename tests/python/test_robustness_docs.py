"""docs/robustness.md and the C++ catalogue name the same cases (no undocumented or untested case)."""
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _names(path: Path, pattern: str) -> set[str]:
    return set(re.findall(pattern, path.read_text(), flags=re.MULTILINE))


def test_every_catalogue_case_is_documented_and_tested():
    # The flight entry points' cases and the packet-interface cases (issue 10) live in two files.
    tested = set()
    for f in ("test_bad_input_catalogue.cpp", "test_bad_input_packets.cpp"):
        tested |= _names(ROOT / "tests/cpp" / f, r"^TEST\(BadInput, (\w+)\)")
    documented = _names(ROOT / "docs/robustness.md", r"^\| `(\w+)` \|")
    cm = (ROOT / "tests/fuzz/CMakeLists.txt").read_text()
    harnesses = re.search(r"set\(STEREONAV_FUZZ_HARNESSES ([^)]*)\)", cm).group(1).split()
    documented -= set(harnesses)  # the fuzzing table's harness rows
    assert len(tested) >= 45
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
