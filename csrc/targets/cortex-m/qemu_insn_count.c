/* A QEMU TCG plugin that counts the guest instructions executed between two marker functions.
 *
 *   qemu-system-arm ... -plugin ./libinsn_count.so,begin=0x1234,end=0x1240,out=counts.bin
 *
 * Every translated block adds its instruction count to a counter when it starts to execute; the
 * first instruction of each marker (a function entry, so the start of a block) reads it.  Each
 * end marker appends, as a little-endian uint64, the instructions executed since the last begin
 * marker: the caller's code between the two calls, the called function whole (soft-float and
 * library routines included) and the end marker's return.  The bench calls empty marker pairs
 * first so that this fixed overhead can be measured and subtracted.
 *
 * QEMU's plugin header (qemu-plugin.h) is not packaged by distributions, so the few entry points
 * used are declared here from the documented plugin API (version 1, QEMU 4.2 and later). */
#include <inttypes.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef uint64_t qemu_plugin_id_t;
struct qemu_plugin_tb;
struct qemu_plugin_insn;
typedef struct qemu_info_t qemu_info_t;
enum qemu_plugin_cb_flags { QEMU_PLUGIN_CB_NO_REGS = 0 };
typedef void (*qemu_plugin_vcpu_tb_trans_cb_t)(qemu_plugin_id_t id, struct qemu_plugin_tb *tb);
typedef void (*qemu_plugin_vcpu_udata_cb_t)(unsigned int vcpu_index, void *userdata);
typedef void (*qemu_plugin_udata_cb_t)(qemu_plugin_id_t id, void *userdata);

void qemu_plugin_register_vcpu_tb_trans_cb(qemu_plugin_id_t id, qemu_plugin_vcpu_tb_trans_cb_t cb);
void qemu_plugin_register_vcpu_tb_exec_cb(struct qemu_plugin_tb *tb, qemu_plugin_vcpu_udata_cb_t cb,
                                          enum qemu_plugin_cb_flags flags, void *userdata);
void qemu_plugin_register_vcpu_insn_exec_cb(struct qemu_plugin_insn *insn,
                                            qemu_plugin_vcpu_udata_cb_t cb,
                                            enum qemu_plugin_cb_flags flags, void *userdata);
void qemu_plugin_register_atexit_cb(qemu_plugin_id_t id, qemu_plugin_udata_cb_t cb, void *userdata);
size_t qemu_plugin_tb_n_insns(const struct qemu_plugin_tb *tb);
struct qemu_plugin_insn *qemu_plugin_tb_get_insn(const struct qemu_plugin_tb *tb, size_t idx);
uint64_t qemu_plugin_insn_vaddr(const struct qemu_plugin_insn *insn);

__attribute__((visibility("default"))) int qemu_plugin_version = 1;

static uint64_t executed, begin_count, begin_addr, end_addr;
static uint64_t *deltas;
static size_t n_deltas, cap_deltas;
static FILE *out;
static int overflow;

static void on_tb(unsigned int vcpu, void *n_insns)
{
    (void)vcpu;
    executed += (uint64_t)(uintptr_t)n_insns;
}

static void on_begin(unsigned int vcpu, void *data)
{
    (void)vcpu;
    (void)data;
    begin_count = executed;
}

static void on_end(unsigned int vcpu, void *data)
{
    (void)vcpu;
    (void)data;
    if (n_deltas == cap_deltas) {
        const size_t cap = cap_deltas ? 2 * cap_deltas : 1u << 16;
        uint64_t *d = realloc(deltas, cap * sizeof *d);
        if (!d) {
            overflow = 1;
            return;
        }
        deltas = d;
        cap_deltas = cap;
    }
    deltas[n_deltas++] = executed - begin_count;
}

static void on_translate(qemu_plugin_id_t id, struct qemu_plugin_tb *tb)
{
    (void)id;
    const size_t n = qemu_plugin_tb_n_insns(tb);
    qemu_plugin_register_vcpu_tb_exec_cb(tb, on_tb, QEMU_PLUGIN_CB_NO_REGS, (void *)(uintptr_t)n);
    for (size_t i = 0; i < n; ++i) {
        struct qemu_plugin_insn *insn = qemu_plugin_tb_get_insn(tb, i);
        const uint64_t pc = qemu_plugin_insn_vaddr(insn);
        if (pc == begin_addr) {
            qemu_plugin_register_vcpu_insn_exec_cb(insn, on_begin, QEMU_PLUGIN_CB_NO_REGS, NULL);
        } else if (pc == end_addr) {
            qemu_plugin_register_vcpu_insn_exec_cb(insn, on_end, QEMU_PLUGIN_CB_NO_REGS, NULL);
        }
    }
}

static void on_exit(qemu_plugin_id_t id, void *data)
{
    (void)id;
    (void)data;
    if (!overflow) {
        fwrite(deltas, sizeof *deltas, n_deltas, out);
    }
    fclose(out);
    free(deltas);
}

__attribute__((visibility("default"))) int
qemu_plugin_install(qemu_plugin_id_t id, const qemu_info_t *info, int argc, char **argv)
{
    (void)info;
    const char *path = NULL;
    for (int i = 0; i < argc; ++i) {
        if (strncmp(argv[i], "begin=", 6) == 0) {
            begin_addr = strtoull(argv[i] + 6, NULL, 0) & ~(uint64_t)1; /* Thumb bit off */
        } else if (strncmp(argv[i], "end=", 4) == 0) {
            end_addr = strtoull(argv[i] + 4, NULL, 0) & ~(uint64_t)1;
        } else if (strncmp(argv[i], "out=", 4) == 0) {
            path = argv[i] + 4;
        }
    }
    if (!begin_addr || !end_addr || !path || !(out = fopen(path, "wb"))) {
        fprintf(stderr, "insn_count: needs begin=ADDR,end=ADDR,out=FILE (a writable file)\n");
        return -1;
    }
    qemu_plugin_register_vcpu_tb_trans_cb(id, on_translate);
    qemu_plugin_register_atexit_cb(id, on_exit, NULL);
    return 0;
}
