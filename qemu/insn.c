/* TCG plugin for qemu-arm 7.2: counts guest instructions executed and prints "insns: N" on
 * stderr at exit. Per translated block, one inline add of the block's instruction count:
 * deterministic, and cheap enough to leave the run's speed alone. With the plugin argument
 * functions=on it also prints "N symbol" lines, largest first: the instructions per
 * function (the ELF symbol of each block's first instruction), each block's executions
 * counted inline. With marks=FILE it counts stretches the program marks: the system call
 * MARK (a number no kernel has: a real kernel answers ENOSYS) with argument 0 starts one and
 * empties FILE, with 1 ends it and writes the instructions between the two calls to FILE,
 * where the program reads them (src/bench/insns.rs). The call ends its translated block, so
 * the count is exact. Built by qemu/count against Debian's qemu 7.2 plugin header. */
#include <inttypes.h>
#include <stdio.h>
#include <string.h>
#include <glib.h>
#include <qemu-plugin.h>

QEMU_PLUGIN_EXPORT int qemu_plugin_version = QEMU_PLUGIN_VERSION;

#define MARK 0x7a11 /* src/bench/insns.rs's MARK */

static uint64_t insns;
static gboolean by_function;
static const char *marks; /* the marks' file, or NULL */
static uint64_t mark_start;

typedef struct {
    const char *symbol;
    uint64_t insns; /* instructions in the block */
    uint64_t runs;  /* executions, added inline */
} Block;

static GPtrArray *blocks;

static void on_translate(qemu_plugin_id_t id, struct qemu_plugin_tb *tb)
{
    if (!by_function) {
        qemu_plugin_register_vcpu_tb_exec_inline(tb, QEMU_PLUGIN_INLINE_ADD_U64, &insns,
                                                 qemu_plugin_tb_n_insns(tb));
        return;
    }
    Block *b = g_new0(Block, 1);
    const char *s = qemu_plugin_insn_symbol(qemu_plugin_tb_get_insn(tb, 0));
    b->symbol = s ? s : "?";
    b->insns = qemu_plugin_tb_n_insns(tb);
    g_ptr_array_add(blocks, b);
    qemu_plugin_register_vcpu_tb_exec_inline(tb, QEMU_PLUGIN_INLINE_ADD_U64, &b->runs, 1);
}

typedef struct {
    const char *symbol;
    uint64_t total;
} Row;

static gint by_total(gconstpointer a, gconstpointer b)
{
    const Row *x = *(Row *const *)a, *y = *(Row *const *)b;
    return x->total < y->total ? 1 : x->total > y->total ? -1 : 0;
}

static void report_functions(void)
{
    GHashTable *sums = g_hash_table_new(g_str_hash, g_str_equal);
    GPtrArray *rows = g_ptr_array_new();
    for (guint i = 0; i < blocks->len; i++) {
        Block *b = g_ptr_array_index(blocks, i);
        Row *r = g_hash_table_lookup(sums, b->symbol);
        if (!r) {
            r = g_new0(Row, 1);
            r->symbol = b->symbol;
            g_hash_table_insert(sums, (gpointer)b->symbol, r);
            g_ptr_array_add(rows, r);
        }
        r->total += b->insns * b->runs;
        insns += b->insns * b->runs;
    }
    g_ptr_array_sort(rows, by_total);
    for (guint i = 0; i < rows->len; i++) {
        Row *r = g_ptr_array_index(rows, i);
        if (r->total)
            fprintf(stderr, "%" PRIu64 " %s\n", r->total, r->symbol);
    }
}

static void on_syscall(qemu_plugin_id_t id, unsigned int vcpu, int64_t num, uint64_t a1,
                       uint64_t a2, uint64_t a3, uint64_t a4, uint64_t a5, uint64_t a6,
                       uint64_t a7, uint64_t a8)
{
    if (num != MARK)
        return;
    FILE *f = fopen(marks, "w");
    if (!f) {
        perror(marks);
        return;
    }
    if (a1 == 0)
        mark_start = insns;
    else
        fprintf(f, "%" PRIu64 "\n", insns - mark_start);
    fclose(f);
}

static void report_at_exit(qemu_plugin_id_t id, void *unused)
{
    if (by_function)
        report_functions();
    fprintf(stderr, "insns: %" PRIu64 "\n", insns);
}

QEMU_PLUGIN_EXPORT int qemu_plugin_install(qemu_plugin_id_t id, const qemu_info_t *info,
                                           int argc, char **argv)
{
    for (int i = 0; i < argc; i++) {
        if (strcmp(argv[i], "functions=on") == 0)
            by_function = TRUE;
        else if (strncmp(argv[i], "marks=", 6) == 0)
            marks = argv[i] + 6;
    }
    if (by_function && marks) {
        /* Per-function counts are summed at exit, not kept running. */
        fprintf(stderr, "insn plugin: marks= and functions=on do not go together\n");
        return -1;
    }
    blocks = g_ptr_array_new();
    qemu_plugin_register_vcpu_tb_trans_cb(id, on_translate);
    if (marks)
        qemu_plugin_register_vcpu_syscall_cb(id, on_syscall);
    qemu_plugin_register_atexit_cb(id, report_at_exit, NULL);
    return 0;
}
