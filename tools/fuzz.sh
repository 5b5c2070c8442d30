#!/usr/bin/env bash
# Longer libFuzzer runs than CI's: tools/fuzz.sh [SECONDS_PER_HARNESS] [HARNESS ...]
# Builds build/sanitize (Clang, ASan + UBSan, libFuzzer) if needed, fuzzes each harness for the
# given time (default 600 s) with 2 jobs, and merges new coverage-increasing inputs into a
# scratch corpus under build/sanitize/tests/fuzz/merged/. Crashes are written to
# build/sanitize/tests/fuzz/artifacts/. A crash becomes a regression test by copying its input
# into tests/fuzz/corpus/<harness>/ (the ctest Fuzz.<harness>.Corpus replays that folder).
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-600}
shift || true
harnesses=("$@")
[ ${#harnesses[@]} -gt 0 ] || harnesses=($(sed -n 's/^set(STEREONAV_FUZZ_HARNESSES \(.*\))$/\1/p' tests/fuzz/CMakeLists.txt))
make -s setup
CC=clang CXX=clang++ .venv/bin/cmake -S . -B build/sanitize -G Ninja -DCMAKE_MAKE_PROGRAM="$PWD/.venv/bin/ninja" \
  -DCMAKE_BUILD_TYPE=RelWithDebInfo -DSTEREONAV_BUILD_FUZZ=ON >/dev/null
.venv/bin/cmake --build build/sanitize -j "$(nproc)"
fz=build/sanitize/tests/fuzz
for h in "${harnesses[@]}"; do
  echo "== fuzzing $h for $secs s"
  mkdir -p "$fz/runs/$h" "$fz/merged/$h" "$fz/artifacts"
  "$fz/stereonav_fuzz_$h" -max_total_time="$secs" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
    -artifact_prefix="$fz/artifacts/$h-" "$fz/runs/$h" "tests/fuzz/corpus/$h"
  "$fz/stereonav_fuzz_$h" -merge=1 "$fz/merged/$h" "$fz/runs/$h" "tests/fuzz/corpus/$h" 2>/dev/null
  echo "   merged corpus: $(ls "$fz/merged/$h" | wc -l) inputs in $fz/merged/$h"
done
