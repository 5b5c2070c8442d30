// The marker functions the instruction counters key on: the default begin / end symbols of the
// project's qemu plugin (tools/profile/qemu_insn_plugin.c), which counts the guest instructions
// between their entries. Include this header in a driver's main file, once per executable.
//
// A driver that defines STEREONAV_PROF_CALLGRIND (after including <valgrind/callgrind.h>) before
// including it gets markers that also toggle callgrind's collection (a client request; run with
// --collect-atstart=no). Without it they are plain functions, which leave a callgrind run that
// toggles on a function name (--toggle-collect) undisturbed. STEREONAV_PROF_DUMP_PER_REGION also
// makes the end marker dump callgrind's counts: one dump, one count, per marked region.
#pragma once

extern "C" {
volatile int stereonav_prof_marker = 0;
// Distinct bodies and noipa, so identical-code folding cannot merge the two into one symbol.
__attribute__((noinline, noipa)) void stereonav_prof_begin() {
  stereonav_prof_marker = 1;
#if defined(STEREONAV_PROF_CALLGRIND)
  CALLGRIND_TOGGLE_COLLECT;
#endif
}
__attribute__((noinline, noipa)) void stereonav_prof_end() {
#if defined(STEREONAV_PROF_CALLGRIND)
  CALLGRIND_TOGGLE_COLLECT;
#if defined(STEREONAV_PROF_DUMP_PER_REGION)
  CALLGRIND_DUMP_STATS;
#endif
#endif
  stereonav_prof_marker = 2;
}
}
