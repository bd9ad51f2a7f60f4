/* tests/test_alloc.c - a failed allocation is all or nothing (run by make test).

   The library's allocator is this file's: it counts every allocation call
   (MD_MALLOC and MD_REALLOC) and the blocks held, and can refuse the k-th
   call. A scenario (build with the box builder, add and renumber elements,
   bond, step with neighbour rebuilds and cracks, groups, clumps, delete,
   checkpoint save and load in memory, a picture and its PNG) runs first
   without refusals, to count its allocation calls K; then once for every
   k = 1..K with the k-th call refused, and once more with the k-th and
   every later one refused until that library call returns (so its error
   path must not need memory). In every run:
     - a call that meets a refusal returns MD_ERR_NOMEM, or MD_OK when the
       refused memory was optional (a shrink, an early neighbour rebuild);
     - after MD_ERR_NOMEM the model is as before the call (a digest of
       every array and setting; neighbour-matrix layout and aX0 excluded,
       they are rebuilt state) and its invariants hold; the scenario then
       repeats the call without refusals and goes on;
     - md_step is the documented exception (it stops mid-call): after its
       MD_ERR_NOMEM the invariants hold, m->step counts the steps taken,
       and the rest of the steps follow;
     - at the end the model equals the run without refusals (except after
       an md_step that lost cracks or finished a step on old rows), the
       loaded checkpoint equals the saved model, and no block is held.
   Closing line: "N passed, N failed"; exit status 1 on any failure. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static long ta_calls;   /* allocation calls so far */
static long ta_fail_at; /* refuse call number ta_fail_at (1 = the first); 0: none */
static int ta_fail_rest;/* ... and every later one, until disarmed */
static long ta_refused; /* refusals so far */
static long ta_live;    /* blocks held */

static int ta_refuse(void)
{
    ta_calls++;
    if (ta_fail_at > 0 && (ta_calls == ta_fail_at || (ta_fail_rest && ta_calls > ta_fail_at))) {
        ta_refused++;
        return 1;
    }
    return 0;
}
static void *ta_malloc(size_t n)
{
    void *p;
    if (ta_refuse()) return NULL;
    if ((p = malloc(n)) != NULL) ta_live++;
    return p;
}
static void *ta_realloc(void *p, size_t n)
{
    void *q;
    if (ta_refuse()) return NULL;
    if ((q = realloc(p, n)) != NULL && !p) ta_live++;
    return q;
}
static void ta_free(void *p)
{
    if (p) { ta_live--; free(p); }
}
#define MD_MALLOC(n) ta_malloc(n)
#define MD_REALLOC(p, n) ta_realloc(p, n)
#define MD_FREE(p) ta_free(p)
#define MATDEM_IMPLEMENTATION
#include "matdem.h"
#include "sink.h"
#include "digest.h"

static uint64_t td_digest_no_cracks(md_model *m)
{
    uint64_t h;
    td_with_cracks = 0;
    h = td_digest(m);
    td_with_cracks = 1;
    return h;
}

static int g_pass, g_fail;
static const char *g_what = "";
#define CHECK(cond, ...)                                                        \
    do {                                                                        \
        if (cond) g_pass++;                                                     \
        else {                                                                  \
            if (g_fail++ < 40) {                                                \
                printf("FAIL %s:%d [k=%ld%s, %s]: ", __FILE__, __LINE__, ta_fail_at, \
                       ta_fail_rest ? "+" : "", g_what);                        \
                printf(__VA_ARGS__);                                            \
                printf("\n");                                                   \
            }                                                                   \
        }                                                                       \
    } while (0)


/* ---- the model's invariants ---- */
static int ta_sorted_ids(const int *ids, int n, int lim)
{
    int k;
    for (k = 0; k < n; k++)
        if (ids[k] < 0 || ids[k] >= lim || (k && ids[k] <= ids[k - 1])) return 0;
    return 1;
}

static int ta_blocks(md_model *m)
{
    md__field f[MD__MAX_FIELDS];
    int n, k, ok = 1;
    n = md__a_fields(m, f);
    for (k = 0; k < n; k++) ok &= md__block_bytes(md__fget(f[k])) >= (size_t)m->in->capA * f[k].size;
    n = md__m_fields(m, f);
    for (k = 0; k < n; k++) ok &= md__block_bytes(md__fget(f[k])) >= (size_t)m->in->capM * f[k].size;
    n = md__slot_fields(m, f, 0);
    for (k = 0; k < n; k++) ok &= md__block_bytes(md__fget(f[k])) >= (size_t)m->in->capM * m->nCol * f[k].size;
    return ok;
}

/* rows ascend, end in padding, hold no self and valid ids; active pairs sit
   in both rows as exact opposites; the mirror index is right when current */
static int ta_rows(const md_model *m, char *why, size_t nwhy)
{
    const int W = m->nCol, v = m->aNum - 1;
    int i, s;
    if (!m->nBall) return 1;
    for (i = 0; i < m->mNum; i++)
        for (s = 0; s < W; s++) {
            const size_t a = (size_t)i * W + s;
            const int j = m->nBall[a];
            int t;
            size_t b;
            if (j < 0 || j > v || j == i || (s && j != v && j <= m->nBall[a - 1]) || (s && m->nBall[a - 1] == v && j != v)) {
                snprintf(why, nwhy, "row %d slot %d holds %d", i, s, j);
                return 0;
            }
            if (j == v) {
                if (m->cFilter[a] || m->tFilter[a] || (m->bFilter && m->bFilter[a]) || m->nFnX[a] != 0) {
                    snprintf(why, nwhy, "padding slot %d of row %d holds state", s, i);
                    return 0;
                }
                continue;
            }
            if (j >= m->mNum) continue;
            t = md_find_slot(m, j, i);
            if (t < 0) { snprintf(why, nwhy, "pair %d-%d only in row %d", i, j, i); return 0; }
            b = (size_t)j * W + t;
            if (m->nFnX[b] != -m->nFnX[a] || m->nFnZ[b] != -m->nFnZ[a] ||
                (m->bFilter && m->bFilter[b] != m->bFilter[a]) ||
                (m->nFsX && (m->nFsX[b] != -m->nFsX[a] || m->nFsZ[b] != -m->nFsZ[a]))) {
                snprintf(why, nwhy, "the rows of pair %d-%d disagree", i, j);
                return 0;
            }
            if (!m->in->needRebuild && m->in->nMirror && m->in->nMirror[a] != t) {
                snprintf(why, nwhy, "nMirror of %d-%d is %d, the slot is %d", i, j, m->in->nMirror[a], t);
                return 0;
            }
        }
    return 1;
}

static void ta_invariants(md_model *m, const char *when)
{
    char why[160] = "";
    int e, g, ok;
    int64_t c;
    CHECK(m->aNum >= 1 && m->aNum <= m->in->capA && m->mNum >= 0 && m->mNum <= m->aNum - 1 && m->mNum <= m->in->capM &&
          m->nCol >= 1, "%s: counts aNum %d mNum %d capA %d capM %d nCol %d", when, m->aNum, m->mNum, m->in->capA,
          m->in->capM, m->nCol);
    if (g_fail) return; /* the rest reads the arrays by those counts */
    CHECK(ta_blocks(m), "%s: an array is smaller than its capacity", when);
    e = m->aNum - 1;
    CHECK(m->aKN[e] == 0 && m->aMatId[e] == -1 && (e == 0 || m->aX[e] == m->aX[e - 1]),
          "%s: the virtual element is not what md__update_virtual makes", when);
    for (e = 0, ok = 1; e < m->aNum - 1; e++) ok &= m->aMatId[e] >= 0 && m->aMatId[e] < m->nMat;
    CHECK(ok, "%s: an element has no material", when);
    for (e = 0, ok = 1; e < m->mNum; e++) ok &= m->rowEvent[e] == 0;
    CHECK(ok, "%s: rowEvent left set", when);
    CHECK(ta_rows(m, why, sizeof why), "%s: %s", when, why);
    for (g = 0, ok = 1; g < m->nGroup; g++) ok &= ta_sorted_ids(m->groups[g].ids, m->groups[g].n, m->aNum - 1);
    for (g = 0; g < m->nForceCut; g++)
        ok &= ta_sorted_ids(m->forceCuts[g].a, m->forceCuts[g].nA, m->aNum - 1) &&
              ta_sorted_ids(m->forceCuts[g].b, m->forceCuts[g].nB, m->aNum - 1);
    CHECK(ok, "%s: a group or force cut holds ids out of order or range", when);
    CHECK(m->nCrack >= 0 && m->nCrack <= m->in->capCrack, "%s: crack log %lld of %lld", when, (long long)m->nCrack,
          (long long)m->in->capCrack);
    for (c = 0, ok = 1; c < m->nCrack; c++)
        ok &= m->cracks[c].i >= -1 && m->cracks[c].i < m->aNum - 1 && m->cracks[c].j >= -1 && m->cracks[c].j < m->aNum - 1;
    CHECK(ok, "%s: a crack names an element that is not there", when);
}

/* ---- calls under refusal ---- */
typedef struct ta_run {
    long nomem;        /* calls that returned MD_ERR_NOMEM */
    long absorbed;     /* calls that met a refusal and still returned MD_OK */
    int step_nomem;    /* an md_step returned MD_ERR_NOMEM: 1 crack log, 2 rebuild, 3 else */
    int ncalls;        /* library calls made through TRY / STEP */
    int bad;           /* something failed: stop the scenario */
} ta_run;
static ta_run R;

/* the calls that met a refusal and returned MD_OK, by name (for the report) */
static const char *ta_abs_name[32];
static long ta_abs_count[32];
static void ta_absorbed(const char *what)
{
    int k;
    R.absorbed++;
    for (k = 0; k < 32 && ta_abs_name[k] && strcmp(ta_abs_name[k], what); k++) {}
    if (k == 32) return;
    ta_abs_name[k] = what;
    ta_abs_count[k]++;
}

/* one library call: on MD_ERR_NOMEM the model must be as before; the call
   is then repeated without refusals */
#define TRY(m, what, call)                                                        \
    do {                                                                          \
        uint64_t d0_ = ta_fail_at ? td_digest(m) : 0; /* armed: the call may fail */ \
        long ref0_ = ta_refused;                                                  \
        md_result r_;                                                             \
        g_what = (what);                                                          \
        R.ncalls++;                                                               \
        r_ = (call);                                                              \
        ta_after(m, r_, ref0_, d0_);                                              \
        if (r_ == MD_ERR_NOMEM && !R.bad) {                                       \
            r_ = (call);                                                          \
            CHECK(r_ == MD_OK, "repeated without refusals: %s", md_result_string(r_)); \
        }                                                                         \
        if (r_ != MD_OK) R.bad = 1;                                               \
    } while (0)

static void ta_after(md_model *m, md_result r, long ref0, uint64_t d0)
{
    const int refused = ta_refused > ref0;
    if (refused) ta_fail_at = 0; /* disarmed: the rest of the scenario runs with memory */
    if (r == MD_OK) {
        if (refused) ta_absorbed(g_what);
        return;
    }
    CHECK(r == MD_ERR_NOMEM && refused, "returned %s (%s)%s", md_result_string(r), md_last_error(m),
          refused ? "" : " without a refusal");
    if (r != MD_ERR_NOMEM || !refused) { R.bad = 1; return; }
    R.nomem++;
    CHECK(td_digest(m) == d0, "MD_ERR_NOMEM left the model changed (%s)", md_last_error(m));
    ta_invariants(m, "after MD_ERR_NOMEM");
}

/* n steps; after an MD_ERR_NOMEM the rest of them */
static void ta_step(md_model *m, int64_t n, const char *what)
{
    int64_t left = n;
    g_what = what;
    while (left > 0 && !R.bad) {
        const int64_t s0 = m->step;
        const long ref0 = ta_refused;
        const uint64_t d0 = ta_fail_at ? td_digest(m) : 0;
        md_result r;
        R.ncalls++;
        r = md_step(m, left);
        left -= m->step - s0;
        if (ta_refused > ref0) ta_fail_at = 0;
        if (r == MD_OK) {
            CHECK(left == 0, "md_step returned MD_OK after %lld of %lld steps", (long long)(n - left), (long long)n);
            if (ta_refused > ref0) ta_absorbed(what);
            break;
        }
        CHECK(r == MD_ERR_NOMEM && ta_refused > ref0, "md_step returned %s (%s)", md_result_string(r),
              md_last_error(m));
        if (r != MD_ERR_NOMEM) { R.bad = 1; break; }
        R.nomem++;
        if (!R.step_nomem)
            R.step_nomem = strstr(md_last_error(m), "crack log") ? 1 : strstr(md_last_error(m), "rebuilding") ? 2 : 3;
        CHECK(left >= 0, "md_step took more steps than asked");
        if (m->step == s0 && !strstr(md_last_error(m), "crack log"))
            CHECK(td_digest(m) == d0, "md_step refused before its first step but changed the model (%s)",
                  md_last_error(m));
        ta_invariants(m, "md_step after MD_ERR_NOMEM");
    }
}

/* md_model_init: a failure leaves the model empty (as md_model_free does)
   and holding nothing; then again without refusals */
static void ta_init(md_model *m, const md_model_desc *desc)
{
    const long live0 = ta_live, ref0 = ta_refused;
    md_result r;
    g_what = "md_model_init";
    R.ncalls++;
    if ((r = md_model_init(m, desc)) == MD_OK) return;
    CHECK(r == MD_ERR_NOMEM && ta_refused > ref0 && ta_live == live0 && m->aNum == 0 && !m->aX,
          "md_model_init failed (%s) without a refusal, holding memory, or not empty", md_result_string(r));
    ta_fail_at = 0;
    R.nomem++;
    if ((r = md_model_init(m, desc)) != MD_OK) R.bad = 1;
}

/* ---- the scenario ---- */
typedef struct ta_out {
    uint64_t final, final_nc, loaded, saved;
    long calls;
    int ncalls, rebuilds, mNum, aNum;
    int64_t cracks, bonds;
} ta_out;

static int ta_ids_of(const md_model *m, const char *g, int *ids, int cap, int every)
{
    const md_group *p = md_get_group(m, g);
    int k, n = 0;
    for (k = 0; p && k < p->n && n < cap; k += every) ids[n++] = p->ids[k];
    return n;
}

static double ta_top; /* the box's top, m */

static void ta_build(md_model *m, int *rock)
{
    md_material soft, hard;
    md_box_desc bd;
    md_box box;
    int soft_id;
    md_material_init(&soft, "soft", 2e7, 0.2, 2e4, 2e5, 0.6, 2600, 0.002);
    md_material_init(&hard, "rock", 4e7, 0.2, 4e4, 4e5, 0.6, 2600, 0.002);
    TRY(m, "md_add_material", md_add_material(m, &soft, &soft_id));
    TRY(m, "md_add_material", md_add_material(m, &hard, rock));
    bd = md_default_box(0.024, 0, 0.02, 0.001, soft_id);
    TRY(m, "md_box_build", md_box_build(m, &bd, &box));
    ta_top = R.bad ? 0 : box.top;
    TRY(m, "md_set_damping", md_set_damping(m, 0.2));
}

/* elements after walls (a renumbering), walls, kinds changed back and forth */
static void ta_elements(md_model *m, int rock)
{
    const md_real zd = (md_real)(ta_top + 0.005); /* above topB */
    md_real x[4] = {0.004, 0.008, 0.012, 0.0141}, y[4] = {0, 0, 0, 0}, z[4] = {zd, zd, zd, zd};
    md_real r[4] = {0.001, 0.001, 0.001, 0.001}, wx[2] = {-0.01, -0.008}, wz[2] = {0.005, 0.005};
    md_obj o = {4, NULL, NULL, NULL, NULL, NULL}, w = {2, NULL, NULL, NULL, NULL, NULL};
    int ids[8], *o2n, first = -1, n, k;
    o.x = x; o.y = y; o.z = z; o.r = r;
    w.x = wx; w.y = y; w.z = wz; w.r = r;
    TRY(m, "md_add_elements model", md_add_elements(m, &o, rock, MD_MODEL, &first));
    ids[0] = first; ids[1] = first + 1; ids[2] = first + 2; ids[3] = first + 3;
    TRY(m, "md_add_group", md_add_group(m, "drop", 4, ids));
    TRY(m, "md_add_elements wall", md_add_elements(m, &w, rock, MD_WALL, NULL));
    n = ta_ids_of(m, "sample", ids, 3, 7);
    o2n = (int *)malloc((size_t)m->aNum * sizeof(int));
    TRY(m, "md_define_wall_element", md_define_wall_element(m, n, ids, o2n));
    for (k = 0; k < n && !R.bad; k++) ids[k] = o2n[ids[k]]; /* their ids as walls */
    free(o2n);
    TRY(m, "md_add_group", md_add_group(m, "frozen", n, ids));
    ids[0] = m->aNum - 3; ids[1] = m->aNum - 2; /* the two walls added last, apart from the rest */
    TRY(m, "md_define_model_element", md_define_model_element(m, 2, ids, NULL));
}

/* a dense plate of small balls dropped on the top as one clump */
static void ta_clump(md_model *m, int rock)
{
    const double p[3] = {0.003, 0, 0.003};
    md_obj dense;
    int first = -1, ids[64], k, n;
    memset(&dense, 0, sizeof dense);
    TRY(m, "md_dense_model", md_dense_model(0.9, 0.0005, MD_SHAPE_BOX, p, &dense));
    if (R.bad) return;
    md_obj_move(&dense, 0.018, 0, ta_top + 0.004);
    TRY(m, "md_add_elements dense", md_add_elements(m, &dense, rock, MD_MODEL, &first));
    n = dense.n < 64 ? dense.n : 64;
    md_obj_free(&dense);
    for (k = 0; k < n; k++) ids[k] = first + k;
    TRY(m, "md_set_clump", md_set_clump(m, n, ids));
}

static void ta_bonds_and_groups(md_model *m, int rock)
{
    md_obj copy;
    TRY(m, "md_set_standard_dt", md_set_standard_dt(m));
    ta_step(m, 100, "md_step settle");
    TRY(m, "md_connect_all", md_connect_all(m, 1e-4));
    TRY(m, "md_set_group_mat", md_set_group_mat(m, "sample", rock));
    TRY(m, "md_group_mat2model", md_group_mat2model(m));
    TRY(m, "md_set_group_outer_bond_rate", md_set_group_outer_bond_rate(m, "sample", 0.5));
    TRY(m, "md_connect_group", md_connect_group(m, "sample", "topPlaten", 1e-4));
    TRY(m, "md_break_group_outer", md_break_group_outer(m, "drop"));
    TRY(m, "md_remove_group_force", md_remove_group_force(m, "drop", "rigB"));
    TRY(m, "md_group2obj", md_group2obj(m, "drop", &copy));
    if (!R.bad) md_obj_free(&copy);
    TRY(m, "md_set_clump", md_set_clump(m, 2, md_get_group(m, "drop")->ids + 2));
    TRY(m, "md_create_clump", md_create_clump(m, 0, NULL, 0.5, 7, NULL));
}

static void ta_motion(md_model *m, int rock)
{
    TRY(m, "md_set_standard_dt", md_set_standard_dt(m));
    ta_step(m, 60, "md_step bonded");
    TRY(m, "md_move_group", md_move_group(m, "topPlaten", 0, 0, 2e-4));
    TRY(m, "md_rotate_group", md_rotate_group(m, "drop", "XZ", 3.0, NULL));
    ta_step(m, 80, "md_step pull");
    TRY(m, "md_move_group", md_move_group(m, "topPlaten", 0, 0, 1e-3)); /* tears the bonds: cracks */
    ta_step(m, 100, "md_step crack");
    TRY(m, "md_minus_group", md_minus_group(m, "sample", "drop", 1.5, NULL));
    TRY(m, "md_del_group_elements", md_del_group_elements(m, 1, (const char *const[]){"frozen"}, NULL));
    ta_step(m, 80, "md_step after deleting");
    ta_clump(m, rock);
    ta_step(m, 60, "md_step with the clump");
}

/* a history of two rows and its plot */
static void ta_history(md_model *m)
{
    md_history h;
    md_plot pl = md_default_plot();
    md_image pic = {0, 0, NULL};
    const char *names[1] = {"cracks"};
    double u[1];
    TRY(m, "md_history_init", md_history_init(&h, 1, 1, names, NULL));
    u[0] = (double)m->nCrack;
    TRY(m, "md_history_record", md_history_record(m, &h, u));
    u[0] += 1;
    TRY(m, "md_history_record", md_history_record(m, &h, u));
    CHECK(R.bad || h.nRow == 2, "the history has %lld rows, not 2", (long long)h.nRow);
    pl.width = 200; pl.height = 150;
    TRY(m, "md_plot_history", md_plot_history(&h, &pl, &pic));
    md_image_free(&pic);
    md_history_free(&h);
}

/* checkpoint to memory and back; a picture of the model and its PNG */
static void ta_output(md_model *m, md_model *m2, ta_out *out)
{
    tf_sink ck = {NULL, 0, 0}, png = {NULL, 0, 0};
    md_image img = {0, 0, NULL};
    md_view v = md_default_view(m);
    md_reference ref;
    double *val = (double *)malloc((size_t)m->aNum * sizeof(double));
    g_what = "md_checkpoint_write";
    TRY(m, "md_checkpoint_write", (ck.n = 0, md_checkpoint_write(m, tf_sink_write, &ck)));
    out->saved = td_digest(m);
    ta_init(m2, NULL);
    TRY(m2, "md_checkpoint_load_memory", md_checkpoint_load_memory(m2, ck.p, ck.n));
    out->loaded = td_digest(m2);
    TRY(m, "md_reference_take", md_reference_take(m, &ref));
    TRY(m, "md_field_values", md_field_values(m, MD_FIELD_SZZ, NULL, val));
    v.width = 200; v.height = 150; v.show_bonds = 1; v.show_cracks = 1; v.field = MD_FIELD_DISPLACEMENT;
    v.ref = &ref;
    TRY(m, "md_render", md_render(m, &v, &img, NULL));
    CHECK(R.bad || (img.w == 200 && img.rgb), "md_render gave no picture");
    TRY(m, "md_image_png_to", (png.n = 0, md_image_png_to(&img, tf_sink_write, &png)));
    md_image_free(&img);
    ta_history(m);
    md_reference_free(&ref);
    free(val); free(ck.p); free(png.p);
}

static void ta_scenario(ta_out *out)
{
    md_model m, m2;
    md_model_desc desc = md_default_model_desc();
    int rock = -1;
    desc.dims = 2;
    memset(&R, 0, sizeof R);
    memset(&m2, 0, sizeof m2);
    ta_init(&m, &desc);
    if (!R.bad) ta_build(&m, &rock);
    if (!R.bad) ta_elements(&m, rock);
    if (!R.bad) ta_bonds_and_groups(&m, rock);
    if (!R.bad) ta_motion(&m, rock);
    if (!R.bad) ta_output(&m, &m2, out);
    if (!R.bad) { ta_invariants(&m, "at the end"); ta_invariants(&m2, "the loaded model"); }
    out->final = td_digest(&m);
    out->final_nc = td_digest_no_cracks(&m);
    out->ncalls = R.ncalls;
    out->rebuilds = m.nRebuild; out->cracks = m.nCrack; out->bonds = md_bond_count(&m);
    out->mNum = m.mNum; out->aNum = m.aNum;
    md_model_free(&m);
    md_model_free(&m2);
}

/* argument: only this k (both modes), for a closer look at one failure */
int main(int argc, char **argv)
{
    ta_out clean, o;
    long K, k, nomem = 0, absorbed = 0, only = argc > 1 ? atol(argv[1]) : 0;
    long lost = 0, stale_equal = 0, stale_differ = 0;
    int mode;
    printf("matdem.h %s allocation tests\n", MATDEM_VERSION_STRING);
    ta_calls = ta_refused = 0;
    ta_fail_at = 0;
    memset(&clean, 0, sizeof clean);
    ta_scenario(&clean);
    K = ta_calls;
    CHECK(!R.bad && clean.loaded == clean.saved, "the scenario without refusals fails, or its checkpoint "
          "does not load as saved");
    CHECK(ta_live == 0, "the scenario without refusals holds %ld blocks at the end", ta_live);
    CHECK(clean.ncalls > 30 && K > 200 && clean.rebuilds > 5 && clean.cracks > 0, "a scenario of %d calls and %ld allocations is too small", clean.ncalls, K);
    printf("  scenario: %d library calls, %ld allocation calls (k = 1..%ld); at the end %d elements (%d active), "
           "%lld bonds, %lld cracks, %d neighbour rebuilds\n", clean.ncalls, K, K, clean.aNum - 1, clean.mNum,
           (long long)clean.bonds, (long long)clean.cracks, clean.rebuilds);
    for (mode = 0; mode < 2 && !g_fail; mode++)
        for (k = only > 0 ? only : 1; k <= (only > 0 ? only : K) && g_fail < 40; k++) {
            ta_calls = ta_refused = 0;
            ta_fail_at = k;
            ta_fail_rest = mode;
            memset(&o, 0, sizeof o);
            ta_scenario(&o);
            CHECK(ta_refused > 0, "no allocation call was refused (the scenario took another path: %ld calls)", ta_calls);
            CHECK(ta_live == 0, "%ld blocks still held after md_model_free", ta_live);
            CHECK(R.bad || o.loaded == o.saved, "the loaded checkpoint differs from the saved model");
            nomem += R.nomem;
            absorbed += R.absorbed;
            if (R.step_nomem == 0 || R.step_nomem == 3) /* every call all or nothing (md_step refused at entry) */
                CHECK(R.bad || o.final == clean.final, "the model at the end differs from the run without refusals");
            else if (R.step_nomem == 1) { /* the crack log lost entries: all else is the same */
                CHECK(R.bad || (o.final_nc == clean.final_nc && o.cracks < clean.cracks),
                      "after lost cracks the model differs elsewhere (%lld cracks, %lld without refusals)",
                      (long long)o.cracks, (long long)clean.cracks);
                lost++;
            } else if (o.final == clean.final) stale_equal++; /* a step finished on the old rows */
            else stale_differ++;
            /* Finishing a step on the old rows is exact unless a pair came
               into range in that very step (then it goes without force for
               it, overlapping by at most the step's displacements). Here no
               pair does, so the end state must be the same; hand-made moves
               (md_move_group above) are rebuilt for at md_step's entry. */
            CHECK(R.step_nomem != 2 || o.final == clean.final,
                  "after a step finished on the old rows the end state differs");
            ta_fail_rest = 0;
        }
    printf("  %ld x 2 runs: %ld calls returned MD_ERR_NOMEM, %ld absorbed a refusal and returned MD_OK\n"
           "  md_step: %ld runs lost cracks (the rest the same), %ld finished a step on the old rows "
           "(then the same end state %ld times, another %ld)\n", K, nomem, absorbed, lost,
           stale_equal + stale_differ, stale_equal, stale_differ);
    printf("  calls that met a refusal and returned MD_OK (the memory was optional):");
    for (k = 0; k < 32 && ta_abs_name[k]; k++) printf("%s %s %ld", k ? "," : "", ta_abs_name[k], ta_abs_count[k]);
    printf("\n");
    printf("%d passed, %d failed\n", g_pass, g_fail);
    return g_fail ? 1 : 0;
}
