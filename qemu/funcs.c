/* TCG plugin for qemu-arm 7.2: guest instructions executed per function (the ELF symbol
 * of each translated block's first instruction), printed at exit as "N symbol" lines on
 * stderr, largest first. One inline add per block execution, as insn.c. Built by
 * qemu/count beside insn.c; used by qemu/profile. */
#include <inttypes.h>
#include <stdio.h>
#include <glib.h>
#include <qemu-plugin.h>

QEMU_PLUGIN_EXPORT int qemu_plugin_version = QEMU_PLUGIN_VERSION;

typedef struct {
    const char *symbol;
    uint64_t insns; /* instructions in the block */
    uint64_t runs;  /* executions, added inline */
} Block;

static GPtrArray *blocks;

static void on_translate(qemu_plugin_id_t id, struct qemu_plugin_tb *tb)
{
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

static void report_at_exit(qemu_plugin_id_t id, void *unused)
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
    }
    g_ptr_array_sort(rows, by_total);
    for (guint i = 0; i < rows->len; i++) {
        Row *r = g_ptr_array_index(rows, i);
        if (r->total)
            fprintf(stderr, "%" PRIu64 " %s\n", r->total, r->symbol);
    }
}

QEMU_PLUGIN_EXPORT int qemu_plugin_install(qemu_plugin_id_t id, const qemu_info_t *info,
                                           int argc, char **argv)
{
    blocks = g_ptr_array_new();
    qemu_plugin_register_vcpu_tb_trans_cb(id, on_translate);
    qemu_plugin_register_atexit_cb(id, report_at_exit, NULL);
    return 0;
}
