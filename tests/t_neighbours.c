/* Section 6 of matdem.h, the neighbour matrix. Independent answers: the
   rows against brute force, the definition of a neighbour checked pair by
   pair and independent of any grid (sorted, symmetric, complete, padded;
   random scenes with far elements, huge walls and 30 octaves of radius);
   every bond kept across a rebuild; a rebuild's cost with one far element
   or one huge wall against the plain block's (processor time). */

/* Neighbour matrix against brute force: a packing with radius ratio 5; rows
   sorted, symmetric for actives, padded with aNum-1, nothing within the search
   range missing; bond state identical across a rebuild. */
static void test_neighbours(void)
{
    md_model m;
    double x[64], y[64], z[64];
    unsigned seed = 11;
    int i, j, k, n = 0, ok_sorted = 1, ok_sym = 1, ok_all = 1, ok_pad = 1;
    TEST("neighbour matrix: sorted, symmetric, complete, state kept");
    tc_model(&m, 0, 0, 3);
    for (k = 0; k < 6; k++) {
        md_real X[64], Y[64], Z[64], R[64];
        md_obj o;
        for (i = 0; i < 40; i++) {
            X[i] = 0.1 * tc_rand(&seed); Y[i] = 0.1 * tc_rand(&seed); Z[i] = 0.1 * tc_rand(&seed);
            R[i] = (md_real)(0.002 + 0.008 * (tc_rand(&seed) + 0.5)); /* radius ratio up to 5 */
        }
        o.n = 40; o.x = X; o.y = Y; o.z = Z; o.r = R; o.groupId = NULL;
        md_add_elements(&m, &o, 0, k < 5 ? MD_MODEL : MD_WALL, NULL);
    }
    (void)x; (void)y; (void)z; (void)n;
    md_set_nearby_ball(&m);
    for (i = 0; i < m.mNum; i++) {
        const int *row = m.nBall + (size_t)i * m.nCol;
        int cnt = 0, pad = 0;
        for (k = 0; k < m.nCol; k++) {
            if (k && row[k] < row[k - 1]) ok_sorted = 0;
            if (row[k] == m.aNum - 1) pad = 1;
            else {
                if (pad) ok_pad = 0;
                cnt++;
                if (row[k] < m.mNum && md_find_slot(&m, row[k], i) < 0) ok_sym = 0;
            }
        }
        for (j = 0; j < m.aNum - 1; j++) { /* brute force */
            double dx = m.aX[j] - m.aX[i], dy = m.aY[j] - m.aY[i], dz = m.aZ[j] - m.aZ[i];
            double rr = m.aR[i] + m.aR[j] + m.dSide;
            if (j != i && dx * dx + dy * dy + dz * dz < rr * rr && md_find_slot(&m, i, j) < 0) ok_all = 0;
        }
        (void)cnt;
    }
    CHECK(ok_sorted && ok_pad, "rows ascend and end in padding");
    CHECK(ok_sym, "every active pair is in both rows");
    CHECK(ok_all, "every element within range is in the row");
    md_connect_all(&m, 0.001);
    m.mVX[0] = 1;
    {
        size_t ns = (size_t)m.mNum * m.nCol, s;
        unsigned char *b0 = (unsigned char *)malloc(ns);
        int *n0 = (int *)malloc(ns * sizeof(int)), same = 1, W0 = m.nCol;
        md_set_standard_dt(&m);
        md_step(&m, 50);
        memcpy(b0, m.bFilter, ns);
        memcpy(n0, m.nBall, ns * sizeof(int));
        md_set_nearby_ball(&m);
        { /* the rebuild sizes the rows to the longest (the moved element may
             widen or narrow them, so the old width W0 bounds nothing) */
            int longest = 0;
            for (i = 0; i < m.mNum; i++) {
                int c = 0;
                for (k = 0; k < m.nCol; k++) c += m.nBall[(size_t)i * m.nCol + k] != m.aNum - 1;
                if (c > longest) longest = c;
            }
            CHECK(m.nCol == (longest > 1 ? longest : 1), "row width %d is the longest row %d after the rebuild",
                  m.nCol, longest);
        }
        for (i = 0; i < m.mNum; i++)
            for (s = 0; s < (size_t)W0; s++) {
                size_t a = (size_t)i * W0 + s;
                int t;
                if (n0[a] == m.aNum - 1 || !b0[a]) continue;
                t = md_find_slot(&m, i, n0[a]);
                if (t < 0 || !m.bFilter[(size_t)i * m.nCol + t]) same = 0;
            }
        CHECK(same, "every bond survives the rebuild");
        free(b0); free(n0);
    }
    md_model_free(&m);
}

/* add n elements from the arrays (any n) */
static md_result th_add(md_model *m, int n, const double *x, const double *y, const double *z, const double *r,
                        md_kind kind)
{
    md_real *b = (md_real *)malloc(sizeof(md_real) * 4 * (size_t)(n > 0 ? n : 1));
    md_obj o;
    md_result res;
    int e;
    if (!b) return MD_ERR_NOMEM;
    o.n = n; o.x = b; o.y = b + n; o.z = b + 2 * n; o.r = b + 3 * n; o.groupId = NULL;
    for (e = 0; e < n; e++) { o.x[e] = x[e]; o.y[e] = y[e]; o.z[e] = z[e]; o.r[e] = r[e]; }
    res = md_add_elements(m, &o, 0, kind, NULL);
    free(b);
    return res;
}

/* The rows against the definition, pair by pair (O(N^2), independent of
   any grid): row i holds, ascending, exactly the real j != i with
   |x_j - x_i| < R_i + R_j + dSide (the same arithmetic in md_real), then
   padding; the width is the longest such list. Returns the pairs that
   differ (0 when all rows are right). */
static int th_rows_vs_brute(const md_model *m, int *width_want)
{
    int i, j, s, bad = 0, maxn = 0;
    int *want = (int *)malloc(sizeof(int) * (size_t)m->aNum);
    for (i = 0; i < m->mNum; i++) {
        int n = 0;
        for (j = 0; j < m->aNum - 1; j++) {
            md_real dx = m->aX[j] - m->aX[i], dy = m->aY[j] - m->aY[i], dz = m->aZ[j] - m->aZ[i];
            md_real rr = m->aR[i] + m->aR[j] + (md_real)m->dSide;
            if (j != i && dx * dx + dy * dy + dz * dz < rr * rr) want[n++] = j;
        }
        if (n > maxn) maxn = n;
        for (s = 0; s < m->nCol; s++) {
            int got = m->nBall[(size_t)i * m->nCol + s], w = s < n ? want[s] : m->aNum - 1;
            if (got != w) bad++;
        }
        if (n > m->nCol) bad += n - m->nCol;
    }
    free(want);
    *width_want = maxn;
    return bad;
}

static double th_rand(unsigned *s) { return tc_rand(s) + 0.5; } /* [0, 1) */

/* Random scenes meant to break a grid: radii over 30 octaves, elements a
   long way off (to MD_MAX_COORD = 1e9 m, the bound md_add_elements keeps),
   a huge wall,
   touching pairs at those distances, in 3D and 2D. */
static void test_nsearch_brute(void)
{
    int dims, sc;
    TEST("neighbour search: rows equal the pairwise definition (far elements, huge walls, 30 octaves of radius)");
    for (dims = 3; dims >= 2; dims--)
        for (sc = 0; sc < 3; sc++) {
            md_model m;
            enum { NA = 700, NW = 120 };
            static double x[NA + NW], y[NA + NW], z[NA + NW], r[NA + NW];
            unsigned seed = 777u + 31u * (unsigned)sc + 1000u * (unsigned)dims;
            int e, want_w = 0, bad;
            md_model_desc d = md_default_model_desc();
            md_material mat = tc_rock();
            d.dims = dims;
            md_model_init(&m, &d);
            md_add_material(&m, &mat, NULL);
            for (e = 0; e < NA + NW; e++) {
                /* a cloud of 0.2 m: radii 1 mm on average, some far larger or smaller */
                double u = th_rand(&seed);
                x[e] = 0.2 * th_rand(&seed); y[e] = dims == 3 ? 0.2 * th_rand(&seed) : 0; z[e] = 0.2 * th_rand(&seed);
                r[e] = 1e-3 * (0.6 + 0.8 * th_rand(&seed));
                if (sc >= 1 && u < 0.05) r[e] *= pow(2.0, 30 * th_rand(&seed) - 15); /* 2^-15 .. 2^15 */
            }
            if (sc == 2) { /* far: pairs touching around +-1e9 (the bound) and 3e8, -7e8, one huge wall, one tiny grain */
                const double far[4] = {1e9 - 1, -1e9 + 1, 3.3e8, -7.3e8};
                for (e = 0; e < 8; e++) {
                    const int k = e / 2;
                    x[e] = far[k] + (e % 2) * 0.125; y[e] = 0; z[e] = (e % 4 == 0) ? far[k] : 0.1;
                    r[e] = 0.1;
                }
                x[NA] = 0.1; y[NA] = dims == 3 ? 0.1 : 0; z[NA] = -1e4 - 0.5; r[NA] = 1e4; /* touches the cloud's floor */
                x[NA + 1] = 0.05; y[NA + 1] = 0; z[NA + 1] = 0.05; r[NA + 1] = 1e-9;
            }
            CHECK(th_add(&m, NA, x, y, z, r, MD_MODEL) == MD_OK && th_add(&m, NW, x + NA, y + NA, z + NA, r + NA, MD_WALL) == MD_OK,
                  "add: %s", m.error);
            CHECK(md_set_nearby_ball(&m) == MD_OK, "rebuild: %s", m.error);
            bad = th_rows_vs_brute(&m, &want_w);
            CHECK(bad == 0 && m.nCol == want_w, "%dD scene %d: %d slots differ from the definition, width %d (want %d)",
                  dims, sc, bad, m.nCol, want_w);
            /* after moving everything (rows kept, state carried): still exact */
            for (e = 0; e < m.mNum; e++) { m.aX[e] += (md_real)(0.003 * tc_rand(&seed)); m.aZ[e] += (md_real)(0.003 * tc_rand(&seed)); }
            CHECK(md_set_nearby_ball(&m) == MD_OK && th_rows_vs_brute(&m, &want_w) == 0 && m.nCol == want_w,
                  "%dD scene %d after a move: rows differ from the definition", dims, sc);
            md_model_free(&m);
        }
}

/* the block of tools/bench (FCC, 5 mm spheres on a floor of wall spheres),
   nx^3 cells, plus one extra element: none (0), an active 100 m away (1),
   or a wall sphere of radius 100 m under the block, touching it (2) */
static void th_block(md_model *m, int nx, int extra)
{
    const double a = sqrt(2.0) * 0.01, bs[4][3] = {{0, 0, 0}, {0.5, 0.5, 0}, {0.5, 0, 0.5}, {0, 0.5, 0.5}};
    const int n = 4 * nx * nx * nx, cap = n + 2 * nx * nx + 1;
    int i, j, k, b, e = 0, f = 0;
    double *x = (double *)malloc(sizeof(double) * 8 * (size_t)cap), *y = x + cap, *z = y + cap, *r = z + cap;
    double *wx = r + cap, *wy = wx + cap, *wz = wy + cap, *wr = wz + cap;
    md_model_desc d = md_default_model_desc();
    md_material mat = tc_rock();
    for (i = 0; i < nx; i++)
        for (j = 0; j < nx; j++)
            for (k = 0; k < nx; k++)
                for (b = 0; b < 4; b++, e++) {
                    x[e] = (i + bs[b][0]) * a; y[e] = (j + bs[b][1]) * a; z[e] = (k + bs[b][2]) * a; r[e] = 0.005;
                    if (k == 0 && bs[b][2] == 0) { wx[f] = x[e]; wy[f] = y[e]; wz[f] = -0.01; wr[f] = 0.005; f++; }
                }
    if (extra == 1) { x[n] = nx * a + 100; y[n] = 0; z[n] = 0; r[n] = 0.005; }
    if (extra == 2) { wx[f] = nx * a / 2; wy[f] = nx * a / 2; wz[f] = -0.005 - 100; wr[f] = 100; f++; }
    d.gravity = 9.81;
    md_model_init(m, &d);
    md_add_material(m, &mat, NULL);
    th_add(m, n + (extra == 1), x, y, z, r, MD_MODEL);
    th_add(m, f, wx, wy, wz, wr, MD_WALL);
    free(x);
    md_set_nearby_ball(m);
}

/* processor time of this process, s: other processes' load does not count */
static double th_now(void) { return (double)clock() / CLOCKS_PER_SEC; }

/* One far element or one huge wall: the rows keep their width, and a
   rebuild costs about what the plain block's does (the old grid, sized by
   the bounding box and the largest radius, took 15-30x: one cell for
   everything; the bound 3x leaves room for noise: processor time, best of
   7 samples of 3 rebuilds each on one thread, the models taken in turn). */
static void test_nsearch_far_wall(void)
{
    md_model m[3];
    double best[3] = {1e30, 1e30, 1e30};
    int k, q, w;
    TEST("neighbour search: one far element or one huge wall keeps the rows and the rebuild cost");
    for (k = 0; k < 3; k++) th_block(&m[k], 8, k);
    CHECK(m[0].nCol == 12 && m[1].nCol == 12 && m[2].nCol == 12, "row widths %d %d %d, want 12 (the block's own)",
          m[0].nCol, m[1].nCol, m[2].nCol);
    CHECK(m[2].dSide == m[0].dSide, "dSide with the huge wall %g, without %g: the wall must not count", m[2].dSide,
          m[0].dSide);
    CHECK(th_rows_vs_brute(&m[1], &w) == 0 && th_rows_vs_brute(&m[2], &w) == 0, "rows differ from the definition");
    {   /* a sphere on a wall sphere 1e4 x larger: dSide from the sphere alone (the lower median) */
        md_model two;
        double x[2] = {0, 1000.1}, y[2] = {0, 0}, z[2] = {0, 0}, r[2] = {0.1, 1000};
        md_model_init(&two, NULL);
        md_add_material(&two, &m[0].Mats[0], NULL);
        th_add(&two, 1, x, y, z, r, MD_MODEL);
        th_add(&two, 1, x + 1, y + 1, z + 1, r + 1, MD_WALL);
        CHECK_REL(two.dSide, 0.4 * 0.1, 1e-15, "dSide of a sphere on a huge wall sphere");
        md_model_free(&two);
    }
    /* the wall is in the rows of the bottom layer: 128 of them */
    for (k = 0, w = 0; k < m[2].mNum; k++) w += md_find_slot(&m[2], k, m[2].aNum - 2) >= 0;
    CHECK(w == 128, "%d rows hold the huge wall, want the 128 of the bottom layer", w);
#ifdef _OPENMP
    w = omp_get_max_threads();
    omp_set_num_threads(1); /* processor time of idle threads' spinning would count */
#endif
    for (q = 0; q < 7; q++)
        for (k = 0; k < 3; k++) {
            double t = th_now();
            md_set_nearby_ball(&m[k]); md_set_nearby_ball(&m[k]); md_set_nearby_ball(&m[k]);
            t = (th_now() - t) / 3;
            if (t < best[k]) best[k] = t;
        }
#ifdef _OPENMP
    omp_set_num_threads(w);
#endif
    CHECK(best[1] < 3 * best[0] && best[2] < 3 * best[0], "rebuild %.3g ms plain, %.3g far (%.2fx), %.3g wall (%.2fx)",
          1e3 * best[0], 1e3 * best[1], best[1] / best[0], 1e3 * best[2], best[2] / best[0]);
    printf("    rebuild of 2048 elements: plain %.3g ms, far element %.2fx, huge wall %.2fx (best of 7)\n",
           1e3 * best[0], best[1] / best[0], best[2] / best[0]);
    for (k = 0; k < 3; k++) md_model_free(&m[k]);
}

static void run_neighbours_tests(void)
{
    printf("6. neighbour matrix\n");
    test_neighbours();
    test_nsearch_brute();
    test_nsearch_far_wall();
}
