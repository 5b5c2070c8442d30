/* QEMU TCG plugin: count executed guest instructions, in total and inside marked regions.
 *
 *   qemu-aarch64 -plugin ./libstereonav_insn.so[,begin=SYM][,end=SYM][,out=FILE] PROGRAM ARGS
 *
 * A region opens when the guest enters the function named by `begin` (default
 * stereonav_prof_begin) and closes when it enters `end` (default stereonav_prof_end); the
 * instructions executed between the two calls are added to the region count, over every
 * begin/end pair of the run. The marker functions' own instructions are counted nowhere.
 * Names are matched with the ELF symbol table that qemu-user reads from the program, so the
 * program must not be stripped. Counting is per translation block (an inline add of the block's
 * instruction count each time it runs), so it is exact for blocks that run to their end; in
 * user-mode code without faults, all of them do.
 *
 * At exit one line is written (to FILE, else to qemu's log, stderr):
 *   insns_region=N regions=R insns_total=T
 * Single-threaded guests only (one vCPU): the counters are not per vCPU. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "qemu_plugin_api.h"

QEMU_PLUGIN_EXPORT int qemu_plugin_version = STEREONAV_QEMU_PLUGIN_API_VERSION;

static uint64_t g_total;        /* every counted instruction (inline adds) */
static uint64_t g_region;       /* instructions inside closed regions */
static uint64_t g_regions;      /* closed regions */
static uint64_t g_open_at;      /* g_total when the open region began */
static int g_open;              /* a region is open */
static char g_begin[256] = "stereonav_prof_begin";
static char g_end[256] = "stereonav_prof_end";
static char g_out[1024];

static void on_begin(unsigned int vcpu, void *udata) {
  (void)vcpu;
  (void)udata;
  g_open_at = g_total;
  g_open = 1;
}

static void on_end(unsigned int vcpu, void *udata) {
  (void)vcpu;
  (void)udata;
  if (!g_open) return; /* an end without a begin: ignored */
  g_region += g_total - g_open_at;
  ++g_regions;
  g_open = 0;
}

static void on_translate(qemu_plugin_id_t id, struct qemu_plugin_tb *tb) {
  (void)id;
  const size_t n = qemu_plugin_tb_n_insns(tb);
  if (n == 0) return;
  const char *sym = qemu_plugin_insn_symbol(qemu_plugin_tb_get_insn(tb, 0));
  if (sym != NULL && strcmp(sym, g_begin) == 0) {
    qemu_plugin_register_vcpu_tb_exec_cb(tb, on_begin, QEMU_PLUGIN_CB_NO_REGS, NULL);
    return;
  }
  if (sym != NULL && strcmp(sym, g_end) == 0) {
    qemu_plugin_register_vcpu_tb_exec_cb(tb, on_end, QEMU_PLUGIN_CB_NO_REGS, NULL);
    return;
  }
  qemu_plugin_register_vcpu_tb_exec_inline(tb, QEMU_PLUGIN_INLINE_ADD_U64, &g_total, (uint64_t)n);
}

static void report_at_exit(qemu_plugin_id_t id, void *udata) {
  (void)id;
  (void)udata;
  char line[256];
  snprintf(line, sizeof line, "insns_region=%llu regions=%llu insns_total=%llu\n", (unsigned long long)g_region,
           (unsigned long long)g_regions, (unsigned long long)g_total);
  if (g_out[0] != '\0') {
    FILE *f = fopen(g_out, "w");
    if (f != NULL) {
      fputs(line, f);
      fclose(f);
      return;
    }
  }
  qemu_plugin_outs(line);
}

/* Copy the value of "key=value" into dst when arg starts with key=; returns 1 on a match. */
static int take(const char *arg, const char *key, char *dst, size_t cap) {
  const size_t k = strlen(key);
  if (strncmp(arg, key, k) != 0 || arg[k] != '=') return 0;
  const char *v = arg + k + 1;
  if (strlen(v) + 1 > cap) return -1;
  memcpy(dst, v, strlen(v) + 1);
  return 1;
}

QEMU_PLUGIN_EXPORT int qemu_plugin_install(qemu_plugin_id_t id, const qemu_info_t *info, int argc, char **argv) {
  (void)info;
  for (int i = 0; i < argc; ++i) {
    int r = take(argv[i], "begin", g_begin, sizeof g_begin);
    if (r == 0) r = take(argv[i], "end", g_end, sizeof g_end);
    if (r == 0) r = take(argv[i], "out", g_out, sizeof g_out);
    if (r != 1) {
      fprintf(stderr, "stereonav insn plugin: bad argument '%s' (expected begin=SYM, end=SYM or out=FILE)\n",
              argv[i]);
      return -1;
    }
  }
  qemu_plugin_register_vcpu_tb_trans_cb(id, on_translate);
  qemu_plugin_register_atexit_cb(id, report_at_exit, NULL);
  return 0;
}
