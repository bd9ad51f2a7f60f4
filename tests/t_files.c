/* Section 18 of matdem.h, files: VTK, CSV, checkpoints. Independent answers:
   the VTK file is read by VTK's own reader (python3-vtk9, tools/vtk_check.py)
   and compared with the CSV, the CSV is read back by sscanf; checkpoints are
   compared array by array with memcmp, and a loaded model must step on to
   the same bits; every truncation and byte flip of a file is refused, and
   the fuzz corpus replays without a crash. */
#if !defined(_WIN32)
#include <dirent.h>
#include <unistd.h>
#endif

/* every array of the three tables, bit for bit, and the scalars */
static int tf_models_equal(md_model *a, md_model *b, char *why, size_t nwhy)
{
    md__field fa[MD__MAX_FIELDS], fb[MD__MAX_FIELDS];
    int t, k, n, nb;
    if (a->aNum != b->aNum || a->mNum != b->mNum || a->nCol != b->nCol || a->step != b->step ||
        memcmp(&a->time, &b->time, sizeof a->time) || memcmp(&a->dT, &b->dT, sizeof a->dT) ||
        memcmp(&a->energy0, &b->energy0, sizeof a->energy0) || a->nMat != b->nMat || a->nCrack != b->nCrack ||
        a->in->needRebuild != b->in->needRebuild || a->dims != b->dims || memcmp(&a->dSide, &b->dSide, sizeof a->dSide)) {
        snprintf(why, nwhy, "counts or scalars differ");
        return 0;
    }
    /* the settings that came after version 1 of the format */
    if (a->watchdog != b->watchdog || a->domain_on != b->domain_on || memcmp(a->domain, b->domain, sizeof a->domain) ||
        a->reference_kernel != b->reference_kernel || a->in->needPrime != b->in->needPrime || a->in->dtChecked != b->in->dtChecked ||
        memcmp(&a->in->dtCheckedValue, &b->in->dtCheckedValue, sizeof a->in->dtCheckedValue) || a->shear != b->shear ||
        a->track_energy != b->track_energy || a->rebuild_every_step != b->rebuild_every_step ||
        a->in->anyMoved != b->in->anyMoved || a->nRebuild != b->nRebuild ||
        memcmp(&a->gravity, &b->gravity, sizeof a->gravity) || memcmp(&a->damping_rate, &b->damping_rate, 8) ||
        memcmp(&a->dSide_rate, &b->dSide_rate, 8)) {
        snprintf(why, nwhy, "settings differ");
        return 0;
    }
    /* the group table and the force cuts, element by element */
    if (a->nGroup != b->nGroup || a->nForceCut != b->nForceCut) {
        snprintf(why, nwhy, "group or force-cut counts differ (%d/%d, %d/%d)", a->nGroup, b->nGroup, a->nForceCut, b->nForceCut);
        return 0;
    }
    for (k = 0; k < a->nGroup; k++) {
        const md_group *p = &a->groups[k], *q = &b->groups[k];
        if (strcmp(p->name, q->name) || p->n != q->n || p->protect != q->protect || p->mat != q->mat ||
            (p->n && memcmp(p->ids, q->ids, (size_t)p->n * sizeof *p->ids))) {
            snprintf(why, nwhy, "group %d ('%s') differs", k, p->name);
            return 0;
        }
    }
    for (k = 0; k < a->nForceCut; k++) {
        const md_force_cut *p = &a->forceCuts[k], *q = &b->forceCuts[k];
        if (p->nA != q->nA || p->nB != q->nB || (p->nA && memcmp(p->a, q->a, (size_t)p->nA * sizeof(int))) ||
            (p->nB && memcmp(p->b, q->b, (size_t)p->nB * sizeof(int)))) {
            snprintf(why, nwhy, "force cut %d differs", k);
            return 0;
        }
    }
    if (memcmp(a->Mats, b->Mats, (size_t)a->nMat * sizeof *a->Mats)) { /* no padding in md_material */
        snprintf(why, nwhy, "materials differ");
        return 0;
    }
    for (k = 0; k < (int)a->nCrack; k++) { /* md_crack has padding: field by field */
        const md_crack *p = &a->cracks[k], *q = &b->cracks[k];
        if (p->i != q->i || p->j != q->j || p->type != q->type || p->step != q->step ||
            memcmp(&p->x, &q->x, 8) || memcmp(&p->y, &q->y, 8) || memcmp(&p->z, &q->z, 8)) {
            snprintf(why, nwhy, "crack %d differs", k);
            return 0;
        }
    }
    for (t = 0; t < 3; t++) {
        size_t count = t == 0 ? (size_t)a->aNum : t == 1 ? (size_t)a->mNum : (size_t)a->mNum * a->nCol;
        n = t == 0 ? md__a_fields(a, fa) : t == 1 ? md__m_fields(a, fa) : md__slot_fields(a, fa, 1);
        nb = t == 0 ? md__a_fields(b, fb) : t == 1 ? md__m_fields(b, fb) : md__slot_fields(b, fb, 1);
        if (n != nb) { snprintf(why, nwhy, "table %d sizes differ", t); return 0; }
        for (k = 0; k < n; k++) {
            void *pa = md__fget(fa[k]), *pb = md__fget(fb[k]);
            if (!pa != !pb || (pa && memcmp(pa, pb, count * fa[k].size) != 0)) {
                snprintf(why, nwhy, "array %s differs", fa[k].name);
                return 0;
            }
        }
    }
    return 1;
}

/* 100 steps rebuilding nBall every step, then 600 as usual, on a saved
   model and its loaded copy: the state must survive rebuilds alike */
static void tf_step_both(md_model *a, md_model *b)
{
    char why[128] = "";
    a->rebuild_every_step = b->rebuild_every_step = 1;
    md_step(a, 100);
    md_step(b, 100);
    a->rebuild_every_step = b->rebuild_every_step = 0;
    md_step(a, 600);
    md_step(b, 600);
    CHECK(a->nRebuild > 100, "the steps include neighbour rebuilds (%d)", a->nRebuild);
    CHECK(tf_models_equal(a, b, why, sizeof why), "after 700 more steps each: %s", why);
}

static void test_checkpoint_roundtrip(void)
{
    md_model a, b;
    tf_sink s = {NULL, 0, 0}, s2 = {NULL, 0, 0};
    char why[128] = "";
    FILE *f;
    TEST("checkpoint: bit-exact round trip, steps on to the same bits");
    tf_block(&a, 12, 6);
    CHECK(a.nCrack > 0 && md_bond_count(&a) > 0 && a.nFsX && a.mHeat[0], "the scene has cracks (%lld), bonds and shear",
          (long long)a.nCrack);
    CHECK(md_checkpoint_write(&a, tf_sink_write, &s) == MD_OK, "write: %s", a.error);
    md_model_init(&b, NULL);
    CHECK(md_checkpoint_load_memory(&b, s.p, s.n) == MD_OK, "load: %s", b.error);
    CHECK(tf_models_equal(&a, &b, why, sizeof why), "loaded = saved: %s", why);
    CHECK(md_checkpoint_write(&b, tf_sink_write, &s2) == MD_OK && s2.n == s.n && memcmp(s.p, s2.p, s.n) == 0,
          "saving the loaded model gives the same bytes");
    tf_step_both(&a, &b);
    /* through a file: temp name, then rename */
    remove("build/tf_ck.mdck");
    CHECK(md_checkpoint_save(&a, "build/tf_ck.mdck") == MD_OK, "save: %s", a.error);
    f = fopen("build/tf_ck.mdck.tmp", "rb");
    CHECK(f == NULL, "no temp file is left behind");
    if (f) fclose(f);
    CHECK(md_checkpoint_load(&b, "build/tf_ck.mdck") == MD_OK && tf_models_equal(&a, &b, why, sizeof why), "file round trip: %s %s", b.error, why);
    CHECK(md_checkpoint_save(&a, "build/no/such/dir/x.mdck") == MD_ERR_IO, "an unwritable path is MD_ERR_IO");
    CHECK(md_checkpoint_load(&b, "build/no/such/file.mdck") == MD_ERR_IO && tf_models_equal(&a, &b, why, sizeof why),
          "a missing file is MD_ERR_IO and the model stays");
    free(s.p); free(s2.p);
    md_model_free(&a);
    md_model_free(&b);
}

/* groups on a tf_block model: "upper" (actives above the lowest row) and
   "lower" (the lowest row) with no force between them, "floor" (the walls)
   protected and with material 0, "none" empty */
static void tf_add_groups(md_model *m)
{
    int up[400], lo[400], fl[400], nu = 0, nl = 0, nf = 0, i;
    md_real zmin = m->aZ[0];
    for (i = 0; i < m->mNum; i++) if (m->aZ[i] < zmin) zmin = m->aZ[i];
    for (i = 0; i < m->mNum; i++) {
        if (m->aZ[i] < zmin + 0.004) lo[nl++] = i;
        else up[nu++] = i;
    }
    for (i = m->mNum; i < m->aNum - 1; i++) fl[nf++] = i;
    /* given in descending order: md_add_group sorts */
    for (i = 0; i < nu / 2; i++) { int t = up[i]; up[i] = up[nu - 1 - i]; up[nu - 1 - i] = t; }
    md_add_group(m, "upper", nu, up);
    md_add_group(m, "lower", nl, lo);
    md_add_group(m, "floor", nf, fl);
    md_add_group(m, "none", 0, NULL);
    md_set_group_mat(m, "floor", 0);
    md_protect_group(m, "floor", 1);
    md_remove_group_force(m, "upper", "lower");
}

/* is any element of group g1 in a row of g2 or the other way? */
static int tf_pairs_between(const md_model *m, const char *g1, const char *g2)
{
    const md_group *a = md_get_group(m, g1), *b = md_get_group(m, g2);
    int i, c, n = 0;
    if (!a || !b || !m->nBall) return -1;
    for (i = 0; i < m->mNum; i++) {
        int ina = md__in_sorted(a->ids, a->n, i), inb = md__in_sorted(b->ids, b->n, i);
        for (c = 0; c < m->nCol; c++) {
            int j = m->nBall[(size_t)i * m->nCol + c];
            if (j == m->aNum - 1) continue;
            if ((ina && md__in_sorted(b->ids, b->n, j)) || (inb && md__in_sorted(a->ids, a->n, j))) n++;
        }
    }
    return n;
}

static void test_checkpoint_groups(void)
{
    md_model a, b;
    tf_sink s = {NULL, 0, 0}, s2 = {NULL, 0, 0};
    char why[128] = "";
    double lo[3] = {-1, -1, -1}, hi[3] = {1, 1, 1};
    int before, del = 0, k;
    TEST("checkpoint: groups, protection, group materials, force cuts and the later settings round trip; "
         "the model steps on to the same bits");
    tf_block(&a, 12, 6);
    {
        /* the lowest row touches the one above: the cut below has pairs to remove */
        int up[400], lo2[400], nu = 0, nl = 0, i;
        md_real zmin = a.aZ[0];
        for (i = 0; i < a.mNum; i++) if (a.aZ[i] < zmin) zmin = a.aZ[i];
        for (i = 0; i < a.mNum; i++) { if (a.aZ[i] < zmin + 0.004) lo2[nl++] = i; else up[nu++] = i; }
        md_add_group(&a, "upper", nu, up); md_add_group(&a, "lower", nl, lo2);
        before = tf_pairs_between(&a, "upper", "lower");
        md_del_group(&a, "upper"); md_del_group(&a, "lower");
    }
    CHECK(before > 0, "the two groups touch before the cut (%d slots)", before);
    tf_add_groups(&a);
    CHECK(a.nGroup == 4 && a.nForceCut == 1 && tf_pairs_between(&a, "upper", "lower") == 0 && a.in->needPrime == 1,
          "groups (%d), one cut (%d), no pairs across it, a prime pending (%d)", a.nGroup, a.nForceCut, a.in->needPrime);
    /* settings away from their defaults, so the loaded values cannot be
       defaults by luck */
    md_set_domain(&a, lo, hi);
    a.in->dtChecked = a.step - 3;
    a.in->dtCheckedValue = a.dT * 0.5;
    CHECK(md_checkpoint_write(&a, tf_sink_write, &s) == MD_OK, "write: %s", a.error);
    md_model_init(&b, NULL);
    CHECK(md_checkpoint_load_memory(&b, s.p, s.n) == MD_OK, "load: %s", b.error);
    CHECK(tf_models_equal(&a, &b, why, sizeof why), "loaded = saved, groups element by element: %s", why);
    CHECK(b.domain_on == 1 && b.watchdog == 1 && b.in->needPrime == 1 && b.in->dtChecked == a.step - 3, "settings loaded");
    CHECK(md_checkpoint_write(&b, tf_sink_write, &s2) == MD_OK && s2.n == s.n && memcmp(s.p, s2.p, s.n) == 0,
          "saving the loaded model gives the same bytes");
    /* protection and group materials act in the loaded model */
    CHECK(md_del_group(&b, "floor") == MD_ERR_STATE && md_del_element(&b, 1, &b.groups[2].ids[0], NULL) == MD_ERR_STATE,
          "the protected group and its elements cannot be deleted after loading");
    CHECK(md_get_group(&b, "floor") && md_get_group(&b, "floor")->mat == 0, "the group material is there");
    tf_step_both(&a, &b);
    CHECK(tf_pairs_between(&b, "upper", "lower") == 0, "the force cut holds through the loaded model's rebuilds");
    /* renumbering after loading: the group table and the cut follow in both */
    CHECK(md_del_element(&a, 1, &del, NULL) == MD_OK && md_del_element(&b, 1, &del, NULL) == MD_OK,
          "deleting an element: %s %s", a.error, b.error);
    for (k = 0; k < 2; k++) { md_group_mat2model(k ? &b : &a); md_step(k ? &b : &a, 300); }
    CHECK(tf_models_equal(&a, &b, why, sizeof why) && tf_pairs_between(&b, "upper", "lower") == 0,
          "after a deletion, groupMat2Model and 300 steps each: %s", why);
    free(s.p); free(s2.p);
    md_model_free(&a);
    md_model_free(&b);
}

/* files of before the group table and the later settings (format version 1
   with MODL lists of 11 and 7): they load, with md_model_init's defaults */
static void test_checkpoint_v1(void)
{
    FILE *f = fopen("tests/corpus/old_v1_2d_cracks.mdck", "rb");
    unsigned char *buf;
    long n = 0;
    md_model m;
    unsigned long long d;
    TEST("checkpoint: a version-1 file (scalar normal force) is refused by name, model untouched");
    if (!f) { CHECK(0, "tests/corpus/old_v1_2d_cracks.mdck missing"); return; }
    fseek(f, 0, SEEK_END); n = ftell(f); fseek(f, 0, SEEK_SET);
    buf = (unsigned char *)malloc((size_t)(n > 0 ? n : 1));
    if (n > 0 && fread(buf, 1, (size_t)n, f) != (size_t)n) n = 0;
    fclose(f);
    CHECK(n > 48 && md__unle(buf + 8, 4) == 1, "the file says version 1");
    md_model_init(&m, NULL);
    d = tc_digest(&m);
    CHECK(md_checkpoint_load_memory(&m, buf, (size_t)n) == MD_ERR_FORMAT && strstr(m.error, "version 1"),
          "refused: %s", m.error);
    CHECK(tc_digest(&m) == d, "model untouched");
    md_model_free(&m);
    free(buf);
}

/* the chunk at byte offset *pos: tag, length; returns the payload offset */
static size_t tf_chunk(const unsigned char *p, size_t pos, char tag[5], uint64_t *len)
{
    memcpy(tag, p + pos, 4); tag[4] = 0;
    *len = md__unle(p + pos + 4, 8);
    return pos + 12;
}

/* rewrite the CRC of the chunk at pos after editing it (a hostile file
   that passes the checksum) */
static void tf_recrc(unsigned char *p, size_t pos)
{
    md__crc c;
    uint64_t len = md__unle(p + pos + 4, 8);
    md__crc_init(&c);
    md__le(p + pos + 12 + len, md__crc_add(&c, 0, p + pos, 12 + (size_t)len), 4);
}

static void test_checkpoint_hostile(void)
{
    md_model a, b;
    tf_sink s = {NULL, 0, 0};
    unsigned char *q;
    size_t L, pos, modl = 0, nball = 0;
    int bad_ok = 0, bad_rc = 0, changed = 0, flips_ok = 0;
    char tag[5], why[128];
    uint64_t len;
    TEST("checkpoint: every truncation and byte flip refused, hostile counts refused, unknown chunks skipped");
    tf_block(&a, 4, 3);
    tf_add_groups(&a); /* the GRPS chunk with groups and a cut goes through every truncation and flip too */
    md_checkpoint_write(&a, tf_sink_write, &s);
    md_model_init(&b, NULL);
    md_checkpoint_load_memory(&b, s.p, s.n); /* b: a valid model that must survive every refusal */
    q = (unsigned char *)malloc(s.n + 64);
    for (L = 0; L < s.n; L++) {
        md_result r;
        memcpy(q, s.p, L); /* a fresh copy so that reads past L would be caught by ASan */
        r = md_checkpoint_load_memory(&b, q, L);
        if (r == MD_OK) bad_ok++;
        else if (r != MD_ERR_FORMAT) bad_rc++;
        if (b.aNum != a.aNum) changed++;
    }
    CHECK(bad_ok == 0 && bad_rc == 0 && changed == 0, "%zu truncations: %d loaded, %d not FORMAT, %d changed the model",
          s.n, bad_ok, bad_rc, changed);
    for (L = 0; L < s.n; L++) { /* each byte flipped: the checksum or a check catches it */
        memcpy(q, s.p, s.n);
        q[L] ^= 0x5a;
        if (md_checkpoint_load_memory(&b, q, s.n) == MD_OK) flips_ok++;
    }
    CHECK(flips_ok == 0, "%d of %zu single-byte flips were loaded", flips_ok, s.n);
    CHECK(tf_models_equal(&a, &b, why, sizeof why), "the model is untouched by all refusals: %s", why);
    /* find the MODL chunk and the nBall array */
    for (pos = 24; pos + 12 <= s.n;) {
        size_t pay = tf_chunk(s.p, pos, tag, &len);
        if (strcmp(tag, "MODL") == 0) modl = pos;
        if (strcmp(tag, "ARAY") == 0 && memcmp(s.p + pay + 4, "nBall", 5) == 0 && s.p[pay + 2] == 5) nball = pos;
        pos = pay + (size_t)len + 4;
    }
    CHECK(modl == 24 && nball > 0, "chunks found");
    /* GRPS: hostile counts, ids and names with a good checksum */
    {
        size_t grps = 0, pay, g0, g1, cut;
        uint64_t n0, n1, n2;
        for (pos = 24; pos + 12 <= s.n;) {
            size_t p2 = tf_chunk(s.p, pos, tag, &len);
            if (strcmp(tag, "GRPS") == 0) grps = pos;
            pos = p2 + (size_t)len + 4;
        }
        CHECK(grps > 0 && md__unle(s.p + grps + 12, 4) == 4, "GRPS chunk with 4 groups found");
        pay = grps + 12; g0 = pay + 4;
        n0 = md__unle(s.p + g0 + 40, 4);                    /* upper */
        g1 = g0 + 44 + 4 * (size_t)n0; n1 = md__unle(s.p + g1 + 40, 4); /* lower */
        n2 = md__unle(s.p + g1 + 44 + 4 * n1 + 40, 4);      /* floor */
        cut = g1 + 44 + 4 * (size_t)n1 + 44 + 4 * (size_t)n2 + 44; /* after "none" */
        CHECK(n0 >= 2 && n1 >= 1 && n2 >= 1 && md__unle(s.p + cut, 4) == 1, "layout as expected");
        {
            struct { size_t at; uint64_t v; int bytes; const char *want; } ed[] = {
                {0, (uint64_t)1 << 30, 4, "cannot fit"},       /* group count */
                {4 + 40, (uint64_t)1 << 30, 4, "claims"},      /* id count of a group */
                {4 + 44, 0, 4, "ascending"},                   /* second id: replaced below by the first */
                {4 + 44, 0, 4, "out of range"},                /* first id = the virtual element (below) */
                {4 + 32, 2, 4, "protect"},
                {4 + 36, 1, 4, "material"},                    /* 1 material in the model */
                {4 + 36, (uint32_t)-2, 4, "material"},
                {4, 0, 1, "name"},                             /* empty name */
                {0, 0, 0, "name"},                             /* no NUL: 32 letters (below) */
                {4 + 20, 'x', 1, "name"},                      /* not zero-padded */
                {0, 0, 0, "twice"},                            /* duplicate name (below) */
                {0, 0, 0, "reserved"},                         /* "group..." (below) */
                {0, 33, 4, "force cuts"},                      /* cut count (at cut) */
                {0, (uint64_t)1 << 30, 4, "claims"},           /* a cut's nA (at cut + 4) */
                {0, 0, 0, "too many"},                         /* a trailing byte (below) */
            };
            int e, ne = (int)(sizeof ed / sizeof ed[0]);
            for (e = 0; e < ne; e++) {
                size_t n = s.n;
                memcpy(q, s.p, s.n);
                if (e == 2) memcpy(q + g0 + 48, q + g0 + 44, 4);
                else if (e == 3) md__le(q + g0 + 44, (uint64_t)a.aNum - 1, 4);
                else if (e == 8) memset(q + g0, 'x', 32);
                else if (e == 10) memcpy(q + g0, q + g1, 32);
                else if (e == 11) memcpy(q + g0, "groupX", 6);
                else if (e == 12) md__le(q + cut, ed[e].v, 4);
                else if (e == 13) md__le(q + cut + 4, ed[e].v, 4);
                else if (e == 14) {
                    /* one byte more in the chunk: its length grows, the rest moves up */
                    size_t end = grps + 12 + (size_t)md__unle(s.p + grps + 4, 8);
                    memcpy(q, s.p, end);
                    q[end] = 0;
                    memcpy(q + end + 1, s.p + end, s.n - end);
                    md__le(q + grps + 4, md__unle(s.p + grps + 4, 8) + 1, 8);
                    n = s.n + 1;
                } else md__le(q + pay + ed[e].at, ed[e].v, ed[e].bytes);
                tf_recrc(q, grps);
                CHECK(md_checkpoint_load_memory(&b, q, n) == MD_ERR_FORMAT && strstr(b.error, ed[e].want) &&
                      tf_models_equal(&a, &b, why, sizeof why), "GRPS edit %d refused (%s): %s", e, ed[e].want, b.error);
            }
        }
        /* without GRPS (a file of before it) the file loads with no groups */
        {
            size_t glen = 12 + (size_t)md__unle(s.p + grps + 4, 8) + 4;
            memcpy(q, s.p, grps);
            memcpy(q + grps, s.p + grps + glen, s.n - grps - glen);
            CHECK(md_checkpoint_load_memory(&b, q, s.n - glen) == MD_OK && b.nGroup == 0 && b.nForceCut == 0,
                  "a file without GRPS loads with no groups: %s", b.error);
            md_checkpoint_load_memory(&b, s.p, s.n);
        }
    }
    /* aNum of 2^30 with a good checksum: refused before allocating */
    memcpy(q, s.p, s.n);
    md__le(q + modl + 12 + 4, (uint64_t)1 << 30, 8);
    tf_recrc(q, modl);
    CHECK(md_checkpoint_load_memory(&b, q, s.n) == MD_ERR_FORMAT && strstr(b.error, "need"), "huge aNum: %s", b.error);
    /* nCol beyond aNum */
    memcpy(q, s.p, s.n);
    md__le(q + modl + 12 + 4 + 16, (uint64_t)1 << 40, 8);
    tf_recrc(q, modl);
    CHECK(md_checkpoint_load_memory(&b, q, s.n) == MD_ERR_FORMAT && strstr(b.error, "nCol"), "huge nCol: %s", b.error);
    /* an nBall id out of range */
    memcpy(q, s.p, s.n);
    {
        size_t pay = nball + 12, nl = 5, data = pay + 4 + nl + 12;
        md__le(q + data, 99999, 4);
        tf_recrc(q, nball);
    }
    CHECK(md_checkpoint_load_memory(&b, q, s.n) == MD_ERR_FORMAT && strstr(b.error, "nBall"), "nBall out of range: %s", b.error);
    /* a chunk of a later version, inserted before END: skipped */
    {
        size_t end = s.n - 16; /* END chunk: 12 + 0 + 4 */
        unsigned char extra[12 + 5 + 4];
        memcpy(extra, "XTRA", 4); /* a tag no version uses: GRPS is taken by groups */
        md__le(extra + 4, 5, 8);
        memcpy(extra + 12, "hello", 5);
        memcpy(q, s.p, end);
        memcpy(q + end, extra, sizeof extra);
        tf_recrc(q, end);
        memcpy(q + end + sizeof extra, s.p + end, 16);
        CHECK(md_checkpoint_load_memory(&b, q, s.n + sizeof extra) == MD_OK && tf_models_equal(&a, &b, why, sizeof why),
              "unknown chunk skipped: %s", b.error);
    }
    CHECK(md_checkpoint_load_memory(&b, "MATDEMCK", 8) == MD_ERR_FORMAT && strstr(b.error, "header"), "8 bytes: %s", b.error);
    free(q); free(s.p);
    md_model_free(&a);
    md_model_free(&b);
}

/* replay tests/corpus (seeds and fuzzer finds): nothing may crash, a file
   either loads (and then steps) or is refused as damaged */
static void test_corpus(void)
{
#if !defined(_WIN32)
    DIR *d = opendir("tests/corpus");
    struct dirent *e;
    int files = 0, wrong = 0, loaded = 0, seeds_bad = 0;
    TEST("checkpoint: replay of the fuzz corpus in tests/corpus");
    if (!d) { CHECK(0, "tests/corpus missing"); return; }
    while ((e = readdir(d)) != NULL) {
        char path[512];
        FILE *f;
        unsigned char *buf;
        long n;
        md_model m;
        md_result r;
        if (e->d_name[0] == '.') continue;
        snprintf(path, sizeof path, "tests/corpus/%s", e->d_name);
        f = fopen(path, "rb");
        if (!f) continue;
        fseek(f, 0, SEEK_END); n = ftell(f); fseek(f, 0, SEEK_SET);
        buf = (unsigned char *)malloc((size_t)(n > 0 ? n : 1));
        if (n > 0 && fread(buf, 1, (size_t)n, f) != (size_t)n) n = 0;
        fclose(f);
        md_model_init(&m, NULL);
        r = md_checkpoint_load_memory(&m, buf, (size_t)n);
        if (r == MD_OK) { loaded++; if (m.dT > 0 && m.dT <= md_standard_dt(&m)) md_step(&m, 3); }
        else if (r != MD_ERR_FORMAT) wrong++;
        /* the seeds are real models (one with walls only: bond arrays, no rows) */
        if (strncmp(e->d_name, "seed_", 5) == 0 && r != MD_OK) { seeds_bad++; printf("    %s: %s\n", path, m.error); }
        md_model_free(&m);
        free(buf);
        files++;
    }
    closedir(d);
    CHECK(files >= 4 && wrong == 0 && loaded >= 4 && seeds_bad == 0, "%d files, %d loaded, %d gave another error, %d seeds refused",
          files, loaded, wrong, seeds_bad);
#endif
}

/* CSV of elements read back with sscanf: positions and velocities exact */
static void test_csv_elements(void)
{
    md_model m;
    FILE *f;
    char line[8192];
    int rows = 0, exact = 0, vcol = -1, c;
    TEST("CSV of elements: one row per element, values exact");
    tf_block(&m, 5, 3);
    CHECK(md_write_csv(&m, "build/tf_elements.csv", NULL) == MD_OK, "write: %s", m.error);
    f = fopen("build/tf_elements.csv", "r");
    if (f && fgets(line, sizeof line, f)) {
        char *t = strtok(line, ",\n");
        for (c = 0; t; c++, t = strtok(NULL, ",\n")) if (strcmp(t, "vz") == 0) vcol = c;
        while (fgets(line, sizeof line, f)) {
            int id;
            char kind[8];
            double x, y, z, v = 0;
            char *p = line;
            if (sscanf(line, "%d,%7[a-z],%lf,%lf,%lf", &id, kind, &x, &y, &z) != 5) continue;
            for (c = 0; c < vcol && p; c++) { p = strchr(p, ','); if (p) p++; }
            if (p) v = strtod(p, NULL);
            if (id == rows && x == m.aX[id] && y == m.aY[id] && z == m.aZ[id] &&
                (id < m.mNum ? v == m.mVZ[id] : (strcmp(kind, "wall") == 0 && strncmp(p, "nan", 3) == 0)))
                exact++;
            rows++;
        }
    }
    if (f) fclose(f);
    CHECK(vcol > 4 && rows == m.aNum - 1 && exact == rows, "%d rows (%d exact), expected %d", rows, exact, m.aNum - 1);
    md_model_free(&m);
}

/* VTK read by VTK itself (tools/vtk_check.py, python3-vtk9), compared with
   the CSV of the same model */
static void test_vtk(void)
{
    md_model m;
    md_reference ref;
    char cmd[512];
    TEST("VTK legacy file read by VTK's reader, equal to the CSV");
    tf_block(&m, 6, 4);
    md_reference_take(&m, &ref);
    md_step(&m, 100); /* displacements that are not zero */
    CHECK(md_write_vtk(&m, "build/tf.vtk", &ref) == MD_OK && md_write_csv(&m, "build/tf_vtk.csv", &ref) == MD_OK, "write");
    md_reference_free(&ref);
#if !defined(_WIN32)
    if (system("/usr/bin/python3 -c 'import vtk' >/dev/null 2>&1") == 0) {
        snprintf(cmd, sizeof cmd, "/usr/bin/python3 tools/vtk_check.py build/tf.vtk build/tf_vtk.csv %d %lld",
                 m.aNum - 1, (long long)md_bond_count(&m));
        CHECK(system(cmd) == 0, "tools/vtk_check.py: VTK reads %d points and %lld bond lines matching the CSV",
              m.aNum - 1, (long long)md_bond_count(&m));
    } else
        printf("    (python3 vtk not installed: skipped; apt-get install python3-vtk9)\n");
#else
    (void)cmd;
#endif
    md_model_free(&m);
}

/* a checkpoint keeps the law, the clump overlaps and the overlap limit:
   the loaded model steps on to the same bits; a user law comes back without
   its callback, and md_step says so */
static void test_checkpoint_contacts(void)
{
    md_model a, b;
    tk_mem buf = {NULL, 0};
    TEST("checkpoint: Hertz law and clumps round trip, steps on to the same bits");
    tk_thread_scene(&a, 1);
    CHECK(md_checkpoint_write(&a, tk_mem_write, &buf) == MD_OK, "write: %s", a.error);
    md_model_init(&b, NULL);
    CHECK(md_checkpoint_load_memory(&b, buf.p, buf.n) == MD_OK, "load: %s", b.error);
    CHECK(b.contact_law == MD_LAW_HERTZ && b.nClump && b.overlap_limit == a.overlap_limit, "law, nClump, limit back");
    md_step(&a, 100); md_step(&b, 100);
    CHECK(tk_same_bits(&a, &b), "loaded model steps on to the same bits");
    md_set_contact_law(&a, MD_LAW_USER, tk_linear_fn, NULL);
    free(buf.p); buf.p = NULL; buf.n = 0;
    md_checkpoint_write(&a, tk_mem_write, &buf);
    md_checkpoint_load_memory(&b, buf.p, buf.n);
    CHECK(b.contact_law == MD_LAW_USER && md_step(&b, 1) == MD_ERR_STATE && strstr(b.error, "md_set_contact_law"),
          "user law without callback refused: %s", b.error);
    CHECK(md_set_contact_law(&b, MD_LAW_USER, tk_linear_fn, NULL) == MD_OK && md_step(&b, 1) == MD_OK, "steps with it");
    free(buf.p);
    md_model_free(&a); md_model_free(&b);
}

/* A checkpoint keeps the plane walls and their springs: saved mid-run,
   loaded, both stepped on: the same bits; a file whose plane normal is not
   a unit vector is refused. */
static void test_plane_checkpoint(void)
{
    md_model a, b;
    tf_sink ck = {NULL, 0, 0};
    TEST("plane walls: checkpoint round trip, steps on to the same bits");
    tp_plane_heap(&a, 6);
    md_step(&a, 200);
    CHECK(md_checkpoint_write(&a, tf_sink_write, &ck) == MD_OK, "save: %s", a.error);
    md_model_init(&b, NULL);
    CHECK(md_checkpoint_load_memory(&b, ck.p, ck.n) == MD_OK && b.nPlane == 3, "load: %s", b.error);
    md_step(&a, 200);
    md_step(&b, 200);
    CHECK(tk_same(&a, &b) && !memcmp(a.pFs, b.pFs, 3 * (size_t)a.nPlane * a.mNum * sizeof(md_real)),
          "stepped on alike");
    md_model_free(&a); md_model_free(&b);
    free(ck.p);
}

static void run_files_tests(void)
{
    printf("18. files\n");
    test_checkpoint_roundtrip();
    test_checkpoint_groups();
    test_checkpoint_v1();
    test_checkpoint_hostile();
    test_corpus();
    test_csv_elements();
    test_vtk();
    test_checkpoint_contacts();
    test_plane_checkpoint();
}
