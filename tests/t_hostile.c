/* Hostile input (issues 15 and 22): each finding of the API fuzzer, as a
   regression test, and the replay of its corpus (tests/corpus_api). The
   invariants and the round trip are those of the fuzzer (fuzz_common.h).
   Under .ci/run's ASan + UBSan build a return of the overflows or of the
   misaligned load fails the run. */
#define FUZZ_API_NO_ENTRY
#include "fuzz_api.c"
#include <limits.h>
#if !defined(_WIN32)
#include <dirent.h>
#endif

static md_material th_rock(void)
{
    md_material mat;
    md_material_init(&mat, "rock", 3e9, 0.2, 1e6, 1e7, 0.6, 2600, 0.01);
    return mat;
}

/* a model with the rock as material 0 */
static void th_model(md_model *m, int dims)
{
    md_model_desc d = md_default_model_desc();
    md_material mat = th_rock();
    d.dims = dims;
    md_model_init(m, &d);
    md_add_material(m, &mat, NULL);
}

/* n elements of radius 0.005 in a row along x at spacing sp, at height z */
static md_result th_row(md_model *m, int n, double sp, double z, md_kind kind)
{
    md_real x[64], y[64], zz[64], r[64];
    md_obj o;
    int k;
    for (k = 0; k < n; k++) { x[k] = (md_real)(k * sp); y[k] = 0; zz[k] = (md_real)z; r[k] = 0.005; }
    o.n = n; o.x = x; o.y = y; o.z = zz; o.r = r; o.groupId = NULL;
    return md_add_elements(m, &o, 0, kind, NULL);
}

static int th_ok(md_model *m, const char *what)
{
    char why[300];
    int ok = fc_invariants(m, 1, why, sizeof why) && fc_roundtrip(m, why, sizeof why);
    CHECK(ok, "%s: %s", what, why);
    return ok;
}

/* the bytes of m now, for "the refusal changed nothing" */
static void th_snap(md_model *m, tf_sink *s) { s->n = 0; fc_bytes(m, s); }
static int th_same(md_model *m, const tf_sink *s)
{
    tf_sink t = {NULL, 0, 0};
    int same = fc_bytes(m, &t) && t.n == s->n && memcmp(t.p, s->p, t.n) == 0;
    free(t.p);
    return same;
}

static void test_hostile_renumber(void)
{
    md_model m;
    TEST("hostile: walls with bond arrays, then actives (renumbering every slot array by its own size)");
    th_model(&m, 3);
    th_row(&m, 4, 0.0099, 0, MD_WALL);
    CHECK(md_connect_all(&m, 1e-9) == MD_OK && m.bFilter && !m.nBall, "walls only: bond arrays without rows");
    /* md__renumber took bFilter (1 byte a slot) for nBall (4 bytes) and wrote past it */
    CHECK(th_row(&m, 6, 0.0099, 0.0099, MD_MODEL) == MD_OK, "actives after the walls: %s", m.error);
    th_ok(&m, "after renumbering");
    CHECK(md_define_wall_element(&m, 1, (const int[]){2}, NULL) == MD_OK, "to a wall: %s", m.error);
    th_ok(&m, "after a wall");
    md_set_standard_dt(&m);
    CHECK(md_step(&m, 20) == MD_OK, "steps: %s", m.error);
    th_ok(&m, "after steps");
    md_model_free(&m);
}

static void test_hostile_width(void)
{
    md_model m;
    int k;
    TEST("hostile: md_connect_all on an empty model, then 12 actives and a step (slot arrays follow the width)");
    th_model(&m, 3);
    CHECK(md_connect_all(&m, 0) == MD_OK, "connect on nothing: %s", m.error);
    for (k = 0; k < 3; k++) CHECK(th_row(&m, 4, 0.0099, 0.0099 * k, MD_MODEL) == MD_OK, "add: %s", m.error);
    md_set_standard_dt(&m);
    CHECK(md_step(&m, 5) == MD_OK, "step: %s", m.error);
    CHECK(m.nCol > 1 && fc_alloc_size(m.bFilter) >= (size_t)m.in->capM * m.nCol &&
              fc_alloc_size(m.nBondRate) >= (size_t)m.in->capM * m.nCol * sizeof(md_real),
          "bond arrays of %zu / %zu bytes for %d x %d slots", fc_alloc_size(m.bFilter), fc_alloc_size(m.nBondRate), m.in->capM, m.nCol);
    th_ok(&m, "after the step");
    /* all actives gone: the width of no rows is 1, and the file loads */
    for (k = 0; m.aNum > 1 && k < 20; k++) md_del_element(&m, 1, (const int[]){0}, NULL);
    CHECK(m.aNum == 1 && m.nCol == 1, "everything deleted: aNum %d nCol %d", m.aNum, m.nCol);
    th_ok(&m, "after deleting all");
    md_model_free(&m);
}

/* a 2 x 2 x 2 block of touching elements with bonds and a clump pair,
   stepped: every slot array, one-byte ones before eight-byte ones */
static void test_hostile_aligned(void)
{
    md_model m;
    md_obj o;
    double p[3] = {0.01, 0.01, 0.01};
    int k;
    TEST("hostile: the rebuild's row copies aligned for their types (overlapping elements balanced)");
    th_model(&m, 3);
    CHECK(md_dense_model(0.9, 0.005, MD_SHAPE_BOX, p, &o) == MD_OK, "dense model");
    CHECK(md_add_elements(&m, &o, 0, MD_MODEL, NULL) == MD_OK, "add: %s", m.error);
    md_dense_free(&o);
    md_connect_all(&m, 1e-9);
    md_set_clump(&m, 2, (const int[]){0, 1});
    md_set_standard_dt(&m);
    m.overlap_limit = INFINITY;
    m.rebuild_every_step = 1;
    CHECK(md_step(&m, 10) == MD_OK, "balance: %s", m.error);
    for (k = 0; k < 3; k++) md_set_nearby_ball(&m);
    th_ok(&m, "dense model balanced");
    md_model_free(&m);
}

static void test_hostile_bounds(void)
{
    md_model m;
    md_real x[2] = {-1e308, 1e308}, y[2] = {0, 0}, z[2] = {0, 0}, r[2] = {0.005, 0.005};
    md_real d1[2] = {(md_real)(MD_MAX_COORD * 0.6), (md_real)(MD_MAX_COORD * 0.6)}, d0[2] = {0, 0};
    md_obj o = {2, x, y, z, r, NULL};
    tf_sink s = {NULL, 0, 0};
    int k;
    TEST("hostile: positions and radii outside the bounds refused by every call that sets them");
    th_model(&m, 3);
    th_row(&m, 3, 0.0099, 0, MD_MODEL);
    th_snap(&m, &s);
    /* +-1e308 made the grid's extent infinite and its sizing loop endless */
    CHECK(md_add_elements(&m, &o, 0, MD_MODEL, NULL) == MD_ERR_ARG && strstr(m.error, "1e+09"), "+-1e308: %s", m.error);
    x[0] = (md_real)(MD_MAX_COORD * 1.0000001); x[1] = 0;
    CHECK(md_add_elements(&m, &o, 0, MD_WALL, NULL) == MD_ERR_ARG, "just past the bound: %s", m.error);
    x[0] = 0; r[1] = (md_real)1e-10;
    CHECK(md_add_elements(&m, &o, 0, MD_MODEL, NULL) == MD_ERR_ARG && strstr(m.error, "radius"), "radius 1e-10: %s", m.error);
    r[1] = (md_real)2e9;
    CHECK(md_add_elements(&m, &o, 0, MD_MODEL, NULL) == MD_ERR_ARG, "radius 2e9: %s", m.error);
    x[0] = (md_real)MD_MAX_COORD; r[1] = (md_real)MD_MIN_RADIUS;
    /* moves: each past the bound, and twice the same id (each move alone fits) */
    CHECK(md_move_elements(&m, 2, (const int[]){0, 0}, d1, d0, d0) == MD_ERR_ARG, "the same id twice: %s", m.error);
    CHECK(md_move_group(&m, "none", 1, 0, 0) == MD_ERR_ARG, "unknown group");
    CHECK(th_same(&m, &s), "the refusals changed the model");
    /* the edges themselves are accepted (a 1e9 m wall far down, a 1 nm one
       far right), and what is accepted saves and loads */
    x[0] = (md_real)-MD_MAX_COORD; z[0] = (md_real)-MD_MAX_COORD; r[0] = (md_real)MD_MAX_RADIUS;
    x[1] = (md_real)MD_MAX_COORD; r[1] = (md_real)MD_MIN_RADIUS;
    CHECK(md_add_elements(&m, &o, 0, MD_WALL, NULL) == MD_OK, "at the bounds: %s", m.error);
    md_set_standard_dt(&m);
    for (k = 0; k < 3; k++) CHECK(md_step(&m, 2) == MD_OK, "steps with elements 2e9 m apart: %s", m.error);
    th_ok(&m, "elements at the bounds");
    free(s.p);
    md_model_free(&m);
}

static void test_hostile_derived(void)
{
    md_model m;
    md_material mat;
    tf_sink s = {NULL, 0, 0};
    int id;
    TEST("hostile: non-finite derived values refused, naming the input (materials, damping, gravity)");
    CHECK(md_material_init(&mat, "d", 3e9, 0.2, 1e6, 1e7, 0.6, 2600, 4.9e-324) == MD_ERR_MATERIAL, "denormal d");
    CHECK(md_material_init(&mat, "d", 3e9, 0.2, 1e6, 1e7, 0.6, 2600, DBL_MAX) == MD_ERR_MATERIAL, "d = 1.8e308");
    CHECK(md_material_init(&mat, "d", 3e9, 0.2, 1e300, 1e7, 0.6, 2600, 0.01) == MD_ERR_MATERIAL, "Tu = 1e300");
    /* the API fuzzer's find: rho = DBL_MIN gives a denormal mass (7e-314 kg), > 0 but
       1 / mass = inf, and the first prime wrote mAX = 0 * inf = NaN */
    CHECK(md_material_init(&mat, "d", 5.7e9, 0.07, 3.7e6, 8.2e7, 0.52, DBL_MIN, 0.015) == MD_ERR_MATERIAL,
          "rho = DBL_MIN (denormal mass)");
    th_model(&m, 3);
    mat = th_rock();
    mat.Tu = 1e300;
    CHECK(md_add_material(&m, &mat, &id) == MD_ERR_MATERIAL && strstr(m.error, "Tu 1e+300"), "md_add_material Tu: %s", m.error);
    mat = th_rock();
    mat.d = DBL_MAX;
    CHECK(md_add_material(&m, &mat, &id) == MD_ERR_MATERIAL && m.nMat == 1, "md_add_material d: %s", m.error);
    th_row(&m, 3, 0.0099, 0, MD_MODEL);
    th_row(&m, 2, 0.0099, -0.0099, MD_WALL);
    {   /* a heavy wall far off: its weight as an active would be infinite */
        md_real x = 1, y = 0, z = 100, r = 10;
        md_obj o = {1, &x, &y, &z, &r, NULL};
        CHECK(md_add_elements(&m, &o, 0, MD_WALL, NULL) == MD_OK, "a heavy wall: %s", m.error);
    }
    th_snap(&m, &s);
    /* mVis = inf and MD_OK before */
    CHECK(md_set_damping(&m, 1.7e308) == MD_ERR_ARG && strstr(m.error, "vRate"), "damping 1.7e308: %s", m.error);
    CHECK(md_set_gravity(&m, 1.7e308) == MD_ERR_ARG && strstr(m.error, "element 5"), "gravity 1.7e308: %s", m.error);
    CHECK(md_balance_standard(&m, 1.5e30) == MD_ERR_ARG && md_standard_balance_steps(&m, 1.5e30) == -1,
          "x = 1.5e30 (was an int64 overflow): %s", m.error);
    CHECK(md_standard_balance_steps(&m, NAN) == -1 && md_standard_balance_steps(&m, -1) == -1, "NaN, -1");
    CHECK(th_same(&m, &s), "the refusals changed the model");
    CHECK(md_set_damping(&m, 0.5) == MD_OK && isfinite(m.mVis[0]), "a real damping");
    {
        md_model_desc d = md_default_model_desc();
        md_model t;
        d.gravity = INFINITY;
        CHECK(md_model_init(&t, &d) == MD_ERR_ARG, "infinite gravity");
        d = md_default_model_desc();
        d.dSide_rate = 1e300;
        CHECK(md_model_init(&t, &d) == MD_ERR_ARG, "dSide_rate 1e300");
        md_model_free(&t);
    }
    th_ok(&m, "after the refusals");
    {   /* a user law comes back from a checkpoint without its callback: the
           prime of a move called NULL (the stand-alone fuzzer's segfault) */
        md_power_law pl = {1, 1};
        md_model t;
        md_real d = (md_real)1e-4, z0 = 0;
        md_set_contact_law(&m, MD_LAW_USER, md_power_law_fn, &pl);
        s.n = 0;
        fc_bytes(&m, &s);
        md_model_init(&t, NULL);
        CHECK(md_checkpoint_load_memory(&t, s.p, s.n) == MD_OK && !t.contact_fn, "loaded: %s", t.error);
        t.in->needPrime = 1;
        CHECK(md_move_elements(&t, 1, (const int[]){0}, &d, &z0, &z0) == MD_ERR_STATE && strstr(t.error, "callback"),
              "a move without the callback: %s", t.error);
        md_model_free(&t);
    }
    free(s.p);
    md_model_free(&m);
}

static void test_hostile_repeat(void)
{
    md_model m;
    md_history h;
    tf_sink s = {NULL, 0, 0};
    double dt;
    int k;
    TEST("hostile: a refused time step is refused again at every call (md_step, md_history_run)");
    th_model(&m, 3);
    th_row(&m, 4, 0.0099, 0, MD_MODEL);
    md_set_standard_dt(&m);
    dt = m.dT;
    m.dT = 10 * dt;
    md_set_nearby_ball(&m);
    th_snap(&m, &s);
    for (k = 0; k < 3; k++)
        CHECK(md_step(&m, 5) == MD_ERR_UNSTABLE && strstr(m.error, "stable limit") && m.step == 0,
              "try %d: %s (step %lld)", k, m.error, (long long)m.step);
    md_history_init(&h, 2, 0, NULL, NULL);
    for (k = 0; k < 2; k++) CHECK(md_history_run(&m, &h, 4, NULL, NULL) == MD_ERR_UNSTABLE && m.step == 0, "history try %d", k);
    CHECK(th_same(&m, &s), "the refusals changed the model");
    m.dT = dt;
    CHECK(md_step(&m, 5) == MD_OK && m.step == 5, "the stable dT steps: %s", m.error);
    md_history_free(&h);
    free(s.p);
    md_model_free(&m);
}

static void test_hostile_overlap(void)
{
    md_model m;
    tf_sink a = {NULL, 0, 0}, b = {NULL, 0, 0}, ra = {NULL, 0, 0}, rb = {NULL, 0, 0};
    int i, j;
    double ratio;
    TEST("hostile: md_check_overlaps refuses after refreshing only the neighbour matrix; md_step reports it once");
    th_model(&m, 3);
    th_row(&m, 4, 0.006, 0, MD_MODEL); /* overlaps of 0.8 R */
    th_snap(&m, &a);
    CHECK(m.in->needRebuild && md_check_overlaps(&m, 0.25, &i, &j, &ratio) == MD_ERR_STATE && i == 0 && j == 1,
          "refused: %s", m.error);
    th_snap(&m, &b);
    CHECK(fc_bytes_rebuilt(a.p, a.n, &ra) && fc_bytes_rebuilt(b.p, b.n, &rb) && ra.n == rb.n && memcmp(ra.p, rb.p, ra.n) == 0,
          "the refusal changed more than the neighbour matrix");
    md_set_standard_dt(&m);
    CHECK(md_step(&m, 3) == MD_ERR_STATE && strstr(m.error, "runs anyway") && m.step == 0, "first md_step: %s", m.error);
    CHECK(md_step(&m, 3) == MD_OK && m.step == 3, "second md_step runs, as the message says: %s", m.error);
    free(a.p); free(b.p); free(ra.p); free(rb.p);
    md_model_free(&m);
}

/* a valid checkpoint, one thing changed, the CRC fixed: refused with the
   rule and a byte offset */
static void th_refused(const tf_sink *s, size_t off, const void *val, size_t n, const char *rule, const char *what)
{
    unsigned char *q = (unsigned char *)malloc(s->n);
    md_model t;
    size_t pos = 24;
    memcpy(q, s->p, s->n);
    memcpy(q + off, val, n);
    while (pos + 12 <= s->n) { /* fix the CRC of the chunk holding off */
        uint64_t len = md__unle(q + pos + 4, 8);
        if (off >= pos && off < pos + 12 + len) {
            md__crc c;
            md__crc_init(&c);
            md__le(q + pos + 12 + len, md__crc_add(&c, 0, q + pos, (size_t)(12 + len)), 4);
        }
        pos += 16 + (size_t)len;
    }
    md_model_init(&t, NULL);
    CHECK(md_checkpoint_load_memory(&t, q, s->n) == MD_ERR_FORMAT && strstr(t.error, rule) && strstr(t.error, "at byte"),
          "%s: %s", what, t.error);
    md_model_free(&t);
    free(q);
}

/* the payload offset of array name in a checkpoint */
static size_t th_array_at(const tf_sink *s, const char *name)
{
    size_t pos = 24, nl = strlen(name);
    while (pos + 12 <= s->n) {
        uint64_t len = md__unle(s->p + pos + 4, 8);
        if (memcmp(s->p + pos, "ARAY", 4) == 0 && md__unle(s->p + pos + 14, 2) == nl && memcmp(s->p + pos + 16, name, nl) == 0)
            return pos + 16 + nl + 12;
        pos += 16 + (size_t)len;
    }
    return 0;
}

static void test_hostile_checkpoint(void)
{
    md_model m;
    tf_sink s = {NULL, 0, 0};
    size_t nb, fn;
    int i, j = 0, q, W, pad;
    md_real nan = (md_real)NAN, big = (md_real)2e9, one = 1;
    TEST("hostile: the loader refuses what the kernel cannot take (a crafted asymmetric neighbour matrix ...)");
    th_model(&m, 3);
    for (i = 0; i < 3; i++) th_row(&m, 5, 0.0099, 0.0099 * i, MD_MODEL);
    md_connect_all(&m, 1e-9);
    md_set_standard_dt(&m);
    md_step(&m, 3);
    CHECK(fc_bytes(&m, &s), "write");
    W = m.nCol;
    nb = th_array_at(&s, "nBall");
    fn = th_array_at(&s, "nFnX");
    CHECK(nb && fn, "arrays found");
    /* row i lists j, row j does not list i: the first md_step wrote the
       pair's mirror one past the end of every slot array */
    for (i = 0, pad = -1; i < m.mNum && pad < 0; i++)
        for (q = 0; q < W; q++) {
            j = m.nBall[(size_t)i * W + q];
            if (j > i && j < m.mNum && m.nBall[(size_t)j * W + W - 1] == m.aNum - 1) { pad = md_find_slot(&m, j, i); break; }
        }
    i--;
    {   /* as the file was made: row j loses its slot of i (every slot
           array shifted, the last slot cleared), written by the library's
           own writer, valid CRCs */
        md_model c;
        md__field f[MD__MAX_FIELDS];
        tf_sink cs = {NULL, 0, 0};
        int t, k, nf;
        md_model_init(&c, NULL);
        md_checkpoint_load_memory(&c, s.p, s.n);
        t = md_find_slot(&c, j, i);
        nf = md__slot_fields(&c, f, 0);
        for (k = 0; k < nf; k++) {
            char *row = (char *)md__fget(f[k]) + (size_t)j * W * f[k].size;
            memmove(row + (size_t)t * f[k].size, row + (size_t)(t + 1) * f[k].size, (size_t)(W - t - 1) * f[k].size);
        }
        md__slot_clear(&c, (size_t)j * W + W - 1);
        CHECK(t >= 0 && md_find_slot(&c, i, j) >= 0 && md_find_slot(&c, j, i) < 0, "row %d lists %d, row %d does not list %d", i, j, j, i);
        fc_bytes(&c, &cs);
        md_model_free(&c);
        md_model_init(&c, NULL);
        CHECK(md_checkpoint_load_memory(&c, cs.p, cs.n) == MD_ERR_FORMAT && strstr(c.error, "not symmetric") &&
                  strstr(c.error, "at byte"), "the crafted file: %s", c.error);
        md_model_free(&c);
        free(cs.p);
    }
    {
        int two[2];
        two[0] = m.nBall[1]; two[1] = m.nBall[0];
        th_refused(&s, nb, two, sizeof two, "ascending", "unsorted row");
        two[0] = 0;
        th_refused(&s, nb, two, sizeof(int), "own element", "a row listing itself");
        two[0] = m.aNum + 5;
        th_refused(&s, nb, two, sizeof(int), "out of range", "an id past the elements");
    }
    th_refused(&s, fn, &nan, sizeof nan, "finite", "a NaN force");
    th_refused(&s, fn + sizeof(md_real), &one, sizeof one, "different states", "a mirror with another force");
    th_refused(&s, th_array_at(&s, "aX"), &big, sizeof big, "outside", "a position past the bounds");
    th_refused(&s, th_array_at(&s, "aR"), &big, sizeof big, "radius", "a radius past the bounds");
    {
        size_t last = (size_t)m.nCol - 1; /* the last slot of row 0 is padding in a row of 5 */
        if (m.nBall[last] == m.aNum - 1) th_refused(&s, fn + last * sizeof(md_real), &one, sizeof one, "padding", "padding with a force");
    }
    th_ok(&m, "the original");
    free(s.p);
    md_model_free(&m);
}

static void test_hostile_dense_roundtrip(void)
{
    md_model m;
    md_obj o;
    double p[3] = {0.03, 0.0, 0.02};
    int k;
    TEST("hostile: what md_dense_model and later calls make saves and loads back");
    th_model(&m, 3);
    CHECK(md_dense_model(1.0, 0.005, MD_SHAPE_BOX, p, &o) == MD_OK, "dense");
    CHECK(md_add_elements(&m, &o, 0, MD_MODEL, NULL) == MD_OK, "add: %s", m.error);
    md_dense_free(&o);
    md_connect_all(&m, 1e-9);
    th_ok(&m, "dense plate bonded");
    md_define_wall_element(&m, 2, (const int[]){0, 1}, NULL);
    th_ok(&m, "two walls");
    while (m.mNum > 0) md_del_element(&m, 1, (const int[]){0}, NULL);
    th_ok(&m, "no actives left (nCol was 2 with one element: 'nCol 2 out of range')");
    for (k = 0; k < 3; k++) md_del_element(&m, 1, (const int[]){0}, NULL);
    th_ok(&m, "walls deleted too");
    md_model_free(&m);
}

static void test_hostile_pictures(void)
{
    md_model m;
    md_image img = {0, 0, NULL};
    md_view v;
    double x[4] = {-1e308, 0, 1e308, NAN}, y0[4] = {1e308, -1e308, NAN, INFINITY}, y1[4] = {0, 1, 2, 3};
    const double *ys[2];
    const char *names[2] = {"a name far longer than the picture is wide ............................................"
                            "......................................................................................",
                            NULL};
    unsigned char ink[3] = {0, 0, 0};
    TEST("hostile: text, lines and plots with huge scales, coordinates and values (no int overflow)");
    CHECK(md_text_width("abc", INT_MAX) == INT_MAX && md_text_width("abc", 46341) == 3 * 6 * 46341 &&
              md_text_width("abc", 0) == 0 && md_text_width(NULL, 1) == 0, "md_text_width saturates");
    CHECK(md_image_init(&img, 40, 30) == MD_OK, "image");
    md_image_text(&img, 0, 0, 46341, ink, "T 46341 * 46341");
    CHECK(img.rgb[0] == 0, "a scale of 46341 paints its first dot");
    md_image_text(&img, INT_MAX - 3, INT_MIN, INT_MAX, ink, "x");
    md_image_text(&img, INT_MIN, 0, 3, ink, "clipped text");
    md_image_line(&img, INT_MIN, INT_MIN, INT_MAX, INT_MAX, ink);
    md_image_rect(&img, INT_MIN, INT_MIN, INT_MAX, INT_MAX, ink);
    md_image_free(&img);
    ys[0] = y0; ys[1] = y1;
    CHECK(md_plot_curves(&img, 300, 200, "t", "x", "y", 4, x, 2, ys, names) == MD_OK, "plot of +-1e308, NaN, inf");
    md_image_free(&img);
    /* a model that blew up (as the watchdog stops it, or with it off):
       non-finite and far positions are drawn, not cast to int */
    th_model(&m, 2);
    th_row(&m, 4, 0.0099, 0, MD_MODEL);
    md_connect_all(&m, 1e-9);
    md_set_standard_dt(&m);
    md_step(&m, 2);
    m.aX[0] = (md_real)NAN; m.aZ[1] = (md_real)INFINITY; m.aX[2] = (md_real)1e300; m.mVX[3] = (md_real)NAN;
    v = md_default_view(&m);
    v.width = 64; v.height = 48;
    v.element = 0; v.show_bonds = v.show_cracks = 1;
    v.field = MD_FIELD_VELOCITY;
    CHECK(md_render(&m, &v, &img, NULL) == MD_OK, "render of non-finite elements: %s", m.error);
    v.pixels_per_m = 1e300;
    CHECK(md_render(&m, &v, &img, NULL) == MD_OK, "render at 1e300 px/m: %s", m.error);
    md_image_free(&img);
    md_model_free(&m);
}

static void test_hostile_builders(void)
{
    md_model m;
    md_box box;
    md_box_desc d;
    md_obj o;
    double p[4] = {1, 1, 1, 0};
    int n;
    TEST("hostile: builders refuse at once (a non-empty model, sizes past MD_MAX_BUILD, clump ids at INT_MIN)");
    th_model(&m, 3);
    d = md_default_box(0.04, 0.04, 0.04, 0.005, 0);
    CHECK(md_box_build(&m, &d, &box) == MD_OK, "a box: %s", m.error);
    /* on a model that holds elements it hung in 2 of 5 fuzz runs; refused now */
    CHECK(md_box_build(&m, &d, &box) == MD_ERR_STATE && strstr(m.error, "empty"), "again on the box: %s", m.error);
    {   /* infinite rates refused before the workflow calls change anything */
        md_sediment_desc sd = md_default_sediment(&box);
        tf_sink s0 = {NULL, 0, 0};
        th_snap(&m, &s0);
        sd.g_boost = INFINITY;
        CHECK(md_box_gravity_sediment(&m, &box, &sd) == MD_ERR_ARG, "g_boost inf: %s", m.error);
        sd = md_default_sediment(&box);
        sd.random_speed = 1e308; /* finite, but its random velocities were not (API fuzzer, seed 13) */
        CHECK(md_box_gravity_sediment(&m, &box, &sd) == MD_ERR_ARG, "random speed 1e308: %s", m.error);
        CHECK(md_box_compact(&m, &box, INFINITY, 1) == MD_ERR_ARG && md_box_compact(&m, &box, 2, INFINITY) == MD_ERR_ARG,
              "compact with inf: %s", m.error);
        CHECK(md_balance_bonded_model(&m, INFINITY) == MD_ERR_ARG, "balance_bonded inf: %s", m.error);
        CHECK(th_same(&m, &s0), "the refusals changed the model");
        free(s0.p);
    }
    md_model_free(&m);
    th_model(&m, 3);
    d = md_default_box(1, 1, 1, 1e-5, 0);
    CHECK(md_box_build(&m, &d, &box) == MD_ERR_ARG && m.aNum == 1, "a 1 m box of 10 um elements: %s", m.error);
    d = md_default_box(1e300, 1e300, 1e300, 1e-300, 0);
    CHECK(md_box_build(&m, &d, &box) == MD_ERR_ARG && m.aNum == 1, "a box of 1e300 m: %s", m.error);
    d = md_default_box(0.04, 0.04, 0.04, 0.005, 0);
    d.boundary_expand = 1e12;
    CHECK(md_box_build(&m, &d, &box) == MD_ERR_ARG && m.aNum == 1, "boundaries reaching 1e10 m: %s", m.error);
    CHECK(md_dense_model(1, 1e-4, MD_SHAPE_BOX, p, &o) == MD_ERR_ARG, "a dense model of 1e12 balls");
    /* clump ids go down from the lowest id in use: INT_MIN - 1 overflowed */
    th_row(&m, 4, 0.0099, 0, MD_MODEL);
    m.groupId[0] = INT_MIN;
    CHECK(md_create_clump(&m, 0, NULL, 0, 1, &n) == MD_ERR_STATE, "clumps below INT_MIN: %s", m.error);
    m.groupId[0] = -20;
    CHECK(md_create_clump(&m, 0, NULL, 0, 1, &n) == MD_OK && n >= 1 && m.groupId[1] == -21, "clumps below -20 (%d)", m.groupId[1]);
    md_model_free(&m);
}

/* every input of tests/corpus_api (what the API fuzzer found or kept): the
   calls replayed with the fuzzer's checks */
static void test_hostile_corpus(void)
{
#if !defined(_WIN32)
    DIR *d = opendir("tests/corpus_api");
    struct dirent *e;
    int files = 0, bad = 0;
    TEST("hostile: replay of the API fuzzer's corpus in tests/corpus_api");
    if (!d) { CHECK(0, "tests/corpus_api missing"); return; }
    while ((e = readdir(d)) != NULL) {
        char path[512], why[600], calls[6000];
        FILE *f;
        unsigned char buf[4096];
        size_t n;
        if (e->d_name[0] == '.') continue;
        snprintf(path, sizeof path, "tests/corpus_api/%s", e->d_name);
        if (!(f = fopen(path, "rb"))) continue;
        n = fread(buf, 1, sizeof buf, f);
        fclose(f);
        files++;
        if (fz_run_case(buf, n, why, sizeof why, calls, sizeof calls)) {
            bad++;
            printf("    %s: %s\n%s", path, why, calls);
        }
    }
    closedir(d);
    CHECK(files >= 10 && bad == 0, "%d inputs, %d failed", files, bad);
#endif
}

/* The virtual element sits on the last element. When that one is active,
   its row's padding (the virtual's id) must never be taken for a pair. The
   fast kernel on rows loaded from a checkpoint (no span table until the
   next rebuild) did: with uniform stiffness the virtual pushed the last
   element and the padding kept cFilter = 1 (the API fuzzer, seed
   20261218). The reference rows read the padding too (a zero force, as
   the virtual has no stiffness); now neither does. Actives only, so the
   last element is active; stepped fresh, then after a load. */
static void test_hostile_padding(void)
{
    md_model m, t;
    tf_sink ck = {NULL, 0, 0};
    int k;
    TEST("hostile: a row's padding is never a pair (the virtual element sits on the last active)");
    for (k = 0; k < 2; k++) {
        th_model(&m, 3);
        th_row(&m, 4, 0.0099, 0.0, MD_MODEL); /* touching, overlapping a little */
        m.reference_kernel = k;
        md_set_standard_dt(&m);
        CHECK(md_step(&m, 1) == MD_OK, "%s", m.error);
        th_ok(&m, k ? "reference kernel, first step" : "fast kernel, first step (after the prime)");
        ck.n = 0;
        CHECK(md_checkpoint_write(&m, tf_sink_write, &ck) == MD_OK, "save: %s", m.error);
        md_model_init(&t, NULL);
        CHECK(md_checkpoint_load_memory(&t, ck.p, ck.n) == MD_OK, "load: %s", t.error);
        CHECK(md_step(&t, 3) == MD_OK, "%s", t.error);
        th_ok(&t, k ? "reference kernel, loaded and stepped" : "fast kernel, loaded and stepped");
        md_model_free(&t);
        md_model_free(&m);
    }
    free(ck.p);
}

/* Forces and energies that overflow (API fuzzer, seeds 1 and 3): a user law
   with a huge coefficient gives an infinite force, which md_move_elements'
   prime reported nowhere (accelerations inf, elements moved); a huge
   velocity made md_energy_reset store an infinite energy0, which the
   loader then refused. Now md_move_elements stops with MD_ERR_UNSTABLE
   before moving anything, and md_energy_reset refuses, changing nothing. */
static void test_hostile_overflow(void)
{
    md_model m;
    md_power_law law = {1.7e308, 1.5};
    const int id[1] = {0};
    const md_real d[1] = {1e-6}, z[1] = {0};
    md_real x0;
    tf_sink ck = {NULL, 0, 0};
    TEST("hostile: an infinite contact force stops md_move_elements, an infinite energy is not a reference");
    th_model(&m, 3);
    th_row(&m, 2, 0.0095, 0.0, MD_MODEL); /* overlapping by 0.5 mm */
    md_set_contact_law(&m, MD_LAW_USER, md_power_law_fn, &law);
    x0 = m.aX[0];
    CHECK(md_move_elements(&m, 1, id, d, z, z) == MD_ERR_UNSTABLE && strstr(m.error, "not finite") && m.aX[0] == x0,
          "a force of 1.7e308 x (5e-4)^1.5: %s", m.error);
    md_model_free(&m);
    th_model(&m, 3);
    th_row(&m, 2, 0.02, 0.0, MD_MODEL);
    md_energy_reset(&m);
    m.mVX[1] = (md_real)1e200;
    th_snap(&m, &ck);
    CHECK(md_energy_reset(&m) == MD_ERR_UNSTABLE && th_same(&m, &ck) && isfinite(m.energy0),
          "kinetic energy of 1e200 m/s refused, nothing changed: %s", m.error);
    {   /* with a move pending too: refused before the move is booked (seed 25) */
        const int w[1] = {1};
        const md_real dx[1] = {1e-6}, zz[1] = {0};
        CHECK(md_move_elements(&m, 1, w, dx, zz, zz) == MD_OK, "%s", m.error);
        th_snap(&m, &ck);
        CHECK(md_energy_reset(&m) == MD_ERR_UNSTABLE && th_same(&m, &ck), "and with a move pending: %s", m.error);
    }
    md_model_free(&m);
    /* a force near the overflow (a power law of coefficient 1e300) books an
       infinite heat while positions stay finite for a step: md_step stops
       (MD_ERR_UNSTABLE) rather than return MD_OK with it (seed 21) */
    th_model(&m, 3);
    th_row(&m, 2, 0.0095, 0.0, MD_MODEL);
    law.c = 1e300;
    md_set_contact_law(&m, MD_LAW_USER, md_power_law_fn, &law);
    md_set_standard_dt(&m);
    {
        md_result r = MD_OK;
        int k, h, finite = 1;
        for (k = 0; k < 50 && r == MD_OK; k++) {
            r = md_step(&m, 1);
            for (h = 0; h < MD_HEAT_COUNT && r == MD_OK; h++) finite &= isfinite(m.mHeat[h][0]) && isfinite(m.mHeat[h][1]);
        }
        CHECK(r == MD_ERR_UNSTABLE && finite, "stopped (%s), and every MD_OK step left finite accounts", m.error);
    }
    md_model_free(&m);
    free(ck.p);
}

/* A model md_model_init did not make (zeroed) or one md_model_free
   emptied has no private state: every call refuses (no crash), and
   md_model_free may be called again. */
static void test_hostile_dead_model(void)
{
    md_model m;
    md_energies e;
    md_real x[1] = {0}, r[1] = {0.005};
    md_obj o = {1, x, x, x, r, NULL};
    const int id[1] = {0};
    int k;
    TEST("hostile: a zeroed or freed model refuses every call, md_model_free twice is safe");
    for (k = 0; k < 2; k++) {
        if (k == 0) memset(&m, 0, sizeof m);
        else { th_model(&m, 3); md_model_free(&m); }
        CHECK(md_step(&m, 1) != MD_OK && md_add_elements(&m, &o, 0, MD_MODEL, NULL) != MD_OK &&
              md_set_nearby_ball(&m) != MD_OK && md_energy(&m, &e) != MD_OK && md_connect_all(&m, 0) != MD_OK &&
              md_add_group(&m, "a", 1, id) != MD_OK && md_define_wall_element(&m, 1, id, NULL) != MD_OK &&
              md_set_standard_dt(&m) != MD_OK && md_energy_reset(&m) != MD_OK && md_del_element(&m, 1, id, NULL) != MD_OK,
              "%s model: calls refused", k ? "a freed" : "a zeroed");
        md_model_free(&m);
        md_model_free(&m);
    }
}

/* With the watchdog off, stepping may carry an element far outside the
   bounds; the neighbour search must still work without undefined
   behaviour: cell coordinates clamp at +-2^62 and the count of a box of
   them overflowed int64 (UBSan, API fuzzer seeds 41 and 42). Elements at
   +-1e300 and one at the origin: the rows are still the pairwise ones. */
static void test_hostile_far_out(void)
{
    md_model m;
    TEST("hostile: elements at +-1e300 (the watchdog off) still give the rows, no overflow");
    th_model(&m, 3);
    th_row(&m, 40, 0.0099, 0.0, MD_MODEL);
    m.watchdog = 0;
    m.aX[0] = (md_real)-1e300; m.aX[39] = (md_real)1e300;
    CHECK(md_set_nearby_ball(&m) == MD_OK, "%s", m.error);
    CHECK(md_find_slot(&m, 1, 0) < 0 && md_find_slot(&m, 1, 2) >= 0 && md_find_slot(&m, 38, 39) < 0,
          "the far ones have no neighbours, the others theirs");
    md_model_free(&m);
}

static void run_hostile_tests(void)
{
    test_hostile_renumber();
    test_hostile_width();
    test_hostile_aligned();
    test_hostile_bounds();
    test_hostile_derived();
    test_hostile_repeat();
    test_hostile_overlap();
    test_hostile_checkpoint();
    test_hostile_dense_roundtrip();
    test_hostile_pictures();
    test_hostile_builders();
    test_hostile_padding();
    test_hostile_overflow();
    test_hostile_dead_model();
    test_hostile_far_out();
    test_hostile_corpus();
}
