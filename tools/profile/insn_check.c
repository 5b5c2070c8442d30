/* Known-count guest program for the instruction-count plugin's self-check (tests/python/
 * test_profile.py): between the two markers it runs a loop of exactly 2 instructions per
 * iteration (aarch64 SUBS + B.NE, written in assembly so the compiler cannot change it), so the
 * plugin must report 2 * N plus a small constant independent of N. */
#include <stdio.h>
#include <stdlib.h>

volatile int stereonav_prof_marker;

/* Distinct bodies, noipa: identical-code folding must not merge the two markers into one symbol. */
__attribute__((noinline, noipa)) void stereonav_prof_begin(void) { stereonav_prof_marker = 1; }
__attribute__((noinline, noipa)) void stereonav_prof_end(void) { stereonav_prof_marker = 2; }

int main(int argc, char **argv) {
  unsigned long n = argc > 1 ? strtoul(argv[1], NULL, 10) : 1000ul;
  if (n == 0) n = 1;
  stereonav_prof_begin();
#if defined(__aarch64__)
  __asm__ __volatile__("1: subs %0, %0, #1\n\tb.ne 1b" : "+r"(n) : : "cc");
#else
#error "insn_check.c is the aarch64 guest of the plugin check"
#endif
  stereonav_prof_end();
  printf("done %lu\n", n);
  return 0;
}
