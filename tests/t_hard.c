/* Hard cases from outside (issue 16): a far element and a huge wall in the
   neighbour search, law-aware time steps, materials from elastic
   constants. Each answer comes from outside our code: the definition of a
   neighbour checked pair by pair, Hertz's impact theory, and the Chung &
   Ooi (2011) benchmark values. */

/* ---- 1. neighbour search ---- */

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


/* ---- 2 and 4. Hertz impacts with materials from elastic constants ---- */

/* Hertz's impact (Johnson 1985, 11.4; Chung & Ooi 2011, eqs. for tests 1
   and 2): for E*, R*, m* and approach speed v, the largest overlap, the
   largest force and the contact time 2 (dmax / v) int_0^1 (1 - x^{5/2})^{-1/2}
   dx = 2 sqrt(pi) G(7/5) / G(9/10) dmax / v = 2.9432 dmax / v */
static void th_hertz_theory(double Es, double Rs, double ms, double v, double out[3])
{
    out[0] = pow(15 * ms * v * v / (16 * Es * sqrt(Rs)), 0.4);
    out[1] = 4.0 / 3.0 * Es * sqrt(Rs) * pow(out[0], 1.5);
    out[2] = 2 * sqrt(MD__PI) * tgamma(1.4) / tgamma(0.9) * out[0] / v;
}

/* E* of two materials, from their elastic constants (the textbook form) */
static double th_estar(double E1, double nu1, double E2, double nu2)
{
    return 1 / ((1 - nu1 * nu1) / E1 + (1 - nu2 * nu2) / E2);
}

typedef struct th_impact {
    /* in */
    const md_material *a, *b;   /* the sphere's material, the other's */
    double Ra, Rb, v, dt;       /* radii, approach speed, step (0: md_set_standard_dt) */
    int wall;                   /* the other is a wall (at rest), else an active: +v/2 and -v/2 */
    int law;                    /* MD_LAW_HERTZ or MD_LAW_USER */
    md_contact_fn fn, stiff;    /* user law and its stiffness */
    void *user;
    double impact_speed;        /* m->impact_speed */
    double probe;               /* overlap at which to read the loading force (0: none) */
    int watchdog;
    /* out */
    md_result r;                /* of the first md_step */
    char error[256];
    double dmax, fmax, tc;      /* largest overlap and force (parabola through the top three
                                   samples), contact time (crossings of Xn = 0, linear) */
    double f_probe;             /* force at overlap probe on the way in (linear between samples) */
    double period_old;          /* the linear element period (the watchdog's before issue 16) */
    double dt_used, energy_err; /* step, and the largest |kinetic + elastic - E0| / E0 */
} th_impact;

/* the top of a parabola through three equally spaced samples */
static double th_peak(double a, double b, double c)
{
    const double den = a - 2 * b + c;
    return den < 0 ? b - 0.125 * (a - c) * (a - c) / den : b;
}

static void th_run_impact(th_impact *t)
{
    md_model m;
    md_model_desc d = md_default_model_desc();
    md_real x[1], y[1] = {0}, z[1] = {0}, r[1];
    md_obj o = {1, x, y, z, r, NULL};
    double g0, tprev = 0, gprev, t_in = -1, t_out = -1, hist[3][2] = {{0, 0}, {0, 0}, {0, 0}}, e0;
    int ia, ib, s, slot, k;
    int64_t n, nmax;
    md_energies en;
    d.gravity = 0; d.damping_rate = 0; d.shear = 0;
    md_model_init(&m, &d);
    md_add_material(&m, t->a, &ia);
    md_add_material(&m, t->b, &ib);
    x[0] = 0; r[0] = (md_real)t->Ra;
    md_add_elements(&m, &o, ia, MD_MODEL, NULL);
    x[0] = (md_real)(t->Ra + t->Rb); r[0] = (md_real)t->Rb;
    md_add_elements(&m, &o, ib, t->wall ? MD_WALL : MD_MODEL, NULL);
    if (t->wall) m.mVX[0] = (md_real)t->v;
    else { m.mVX[0] = (md_real)(t->v / 2); m.mVX[1] = (md_real)(-t->v / 2); }
    md_set_contact_law(&m, t->law, t->law == MD_LAW_USER ? t->fn : NULL, t->user);
    if (t->stiff) md_set_contact_stiffness(&m, t->stiff);
    m.impact_speed = t->impact_speed;
    m.watchdog = t->watchdog;
    md_set_nearby_ball(&m);
    t->period_old = 2 * MD__PI * sqrt(2 * m.mM[0] / sqrt((double)m.aKN[0] * m.aKN[0] + (double)m.aKS[0] * m.aKS[0]));
    if (t->dt > 0) m.dT = t->dt;
    else md_set_standard_dt(&m);
    t->dt_used = m.dT;
    /* start a third of a step's travel before contact */
    g0 = 0.3 * t->v * m.dT;
    m.aX[1] = (md_real)(t->Ra + t->Rb + g0);
    md_set_nearby_ball(&m);
    slot = md_find_slot(&m, 0, 1);
    md_energy(&m, &en);
    e0 = en.kinetic + en.elastic;
    t->energy_err = 0;
    t->dmax = t->fmax = t->tc = t->f_probe = 0;
    gprev = g0;
    nmax = (int64_t)(1e6);
    t->r = MD_OK;
    t->error[0] = 0;
    for (n = 0; n < nmax && t_out < 0; n++) {
        double g, f;
        md_result rr = md_step(&m, 1);
        if (rr != MD_OK) { t->r = rr; snprintf(t->error, sizeof t->error, "%s", m.error); break; }
        g = md__slot_gap(&m, 0, (size_t)slot);
        f = -tcx_fn(&m, 0, slot);
        if (t_in < 0 && g < 0) t_in = tprev + m.dT * gprev / (gprev - g);
        if (t_in >= 0 && gprev < 0 && g >= 0) t_out = tprev + m.dT * gprev / (gprev - g);
        if (t->probe > 0 && t->f_probe == 0 && -g >= t->probe && t_in >= 0) { /* loading branch: interpolate */
            const double gp = -gprev, fp = hist[2][1];
            t->f_probe = fp + (f - fp) * (t->probe - gp) / (-g - gp);
        }
        for (k = 0; k < 2; k++) { hist[k][0] = hist[k + 1][0]; hist[k][1] = hist[k + 1][1]; }
        hist[2][0] = -g; hist[2][1] = f;
        if (hist[1][0] > 0 && hist[1][0] >= hist[0][0] && hist[1][0] >= hist[2][0])
            t->dmax = th_peak(hist[0][0], hist[1][0], hist[2][0]);
        if (hist[1][1] > 0 && hist[1][1] >= hist[0][1] && hist[1][1] >= hist[2][1])
            t->fmax = th_peak(hist[0][1], hist[1][1], hist[2][1]);
        md_energy(&m, &en);
        if (fabs(en.kinetic + en.elastic - e0) / e0 > t->energy_err) t->energy_err = fabs(en.kinetic + en.elastic - e0) / e0;
        gprev = g; tprev = m.time;
    }
    (void)s;
    t->tc = t_out > 0 ? t_out - t_in : 0;
    md_model_free(&m);
}

/* the analytic answer of an impact: E* from the elastic constants of the
   two materials (or E*, if given), R*, m* from the radii and the sphere's
   mass rho 4/3 pi R^3 */
static void th_theory_of(const th_impact *t, double out[3])
{
    const double Es = th_estar(t->a->E, t->a->nu, t->b->E, t->b->nu);
    const double Rs = t->Ra * t->Rb / (t->Ra + t->Rb), ma = t->a->rho * 4.0 / 3.0 * MD__PI * pow(t->Ra, 3);
    const double mb = t->b->rho * 4.0 / 3.0 * MD__PI * pow(t->Rb, 3);
    th_hertz_theory(Es, Rs, t->wall ? ma : ma * mb / (ma + mb), t->v, out);
}

static void th_impact_init(th_impact *t, const md_material *a, const md_material *b, double Ra, double Rb, double v,
                           int wall, double steps_per_contact)
{
    double th[3];
    memset(t, 0, sizeof *t);
    t->a = a; t->b = b; t->Ra = Ra; t->Rb = Rb; t->v = v; t->wall = wall; t->law = MD_LAW_HERTZ; t->watchdog = 1;
    th_theory_of(t, th);
    t->dt = steps_per_contact > 0 ? th[2] / steps_per_contact : 0;
}



/* The materials: elastic constants as users give them. Independent answers:
   the element modulus the Hertz law reads is E / (1 - nu^2) (so a pair's
   E* is the textbook 1 / ((1 - nu1^2)/E1 + (1 - nu2^2)/E2)), the masses
   are rho pi d^3 / 6 or rho d^3 / sqrt 2, nu goes to 0.5, and each
   refusal names the limit that applies. Exact up to rounding: 1e-14. */
static void test_material_elastic(void)
{
    md_material glass, steel, al, rubber, bad, rock, back;
    md_model m;
    char why[400];
    double E1 = 4.8e10, nu1 = 0.2, E2 = 2.1e11, nu2 = 0.29, R1 = 0.01, R2 = 0.02, delta = 1e-5, Es, Rs, f;
    md_real x[2] = {0, 0}, y[2] = {0, 0}, z[2] = {0, 0}, r[2];
    md_obj o = {1, x, y, z, r, NULL};
    int ig, is;
    TEST("materials from elastic constants: Hertz modulus E/(1 - nu^2), sphere or MatDEM mass, nu to 0.5, named limits");
    CHECK(md_material_init_elastic(&glass, "glass", E1, nu1, 2800, 0.02, 0.35, MD_MASS_SPHERE) == MD_OK, "glass");
    CHECK(md_material_init_elastic(&steel, "steel", E2, nu2, 7850, 0.04, 0.3, MD_MASS_MATDEM) == MD_OK, "steel");
    CHECK(md_material_init_elastic(&al, "aluminium", 7.0e10, 0.33, 2700, 0.2, 0.0, MD_MASS_SPHERE) == MD_OK,
          "aluminium, nu 0.33 (refused by the lattice map)");
    CHECK(md_material_init_elastic(&rubber, "rubber", 1e7, 0.5, 1100, 0.01, 0.8, MD_MASS_SPHERE) == MD_OK,
          "nu 0.5 (incompressible)");
    CHECK_REL(glass.kn / (MD__PI * 0.01), E1 / (1 - nu1 * nu1), 1e-14, "glass: kn / (pi R) = E / (1 - nu^2)");
    CHECK_REL(rubber.kn / (MD__PI * 0.005), 1e7 / 0.75, 1e-14, "rubber: kn / (pi R) = 4E/3");
    CHECK_REL(glass.ks / glass.kn, 2 * (1 - nu1) / (2 - nu1), 1e-14, "ks / kn = 2(1 - nu)/(2 - nu) (Mindlin)");
    CHECK_REL(glass.mass, 2800 * MD__PI * 0.02 * 0.02 * 0.02 / 6, 1e-14, "sphere mass rho pi d^3 / 6");
    CHECK_REL(steel.mass, 7850 * 0.04 * 0.04 * 0.04 / sqrt(2.0), 1e-14, "MatDEM mass rho d^3 / sqrt 2");
    CHECK(glass.kind == MD_MATERIAL_ELASTIC && glass.fb == 0 && glass.fs0 == 0 && glass.mup == 0.35,
          "elastic kind, no bond strength, mu as given");
    /* refusals, each naming its limit */
    CHECK(md_material_init_elastic(&bad, "jelly", 1e7, 0.51, 1000, 0.01, 0.5, MD_MASS_SPHERE) == MD_ERR_MATERIAL &&
          md_material_check(&bad, why, sizeof why) == MD_ERR_MATERIAL && strstr(why, "isotropic elasticity"),
          "nu 0.51 refused by elasticity's limit: %s", why);
    CHECK(md_material_init_elastic(&bad, "x", 1e7, 0.3, 1000, 0.01, 0.5, 7) == MD_ERR_MATERIAL &&
          md_material_check(&bad, why, sizeof why) == MD_ERR_MATERIAL && strstr(why, "mass rule"),
          "mass rule 7 refused: %s", why);
    CHECK(md_material_init(&rock, "aluminium as rock", 7.0e10, 0.33, 1e6, 1e7, 0.6, 2700, 0.01) == MD_ERR_MATERIAL &&
          md_material_check(&rock, why, sizeof why) == MD_ERR_MATERIAL && strstr(why, "bonded-lattice") &&
          strstr(why, "md_material_init_elastic"),
          "nu 0.33 for the lattice map: refused, naming the lattice's limit and the way out: %s", why);
    /* in a model: the elements scale with radius; the pair force is Hertz with the textbook E* */
    md_model_init(&m, NULL);
    md_add_material(&m, &glass, &ig);
    md_add_material(&m, &steel, &is);
    r[0] = (md_real)R1; md_add_elements(&m, &o, ig, MD_MODEL, NULL);
    x[0] = (md_real)(R1 + R2); r[0] = (md_real)R2; md_add_elements(&m, &o, is, MD_MODEL, NULL);
    CHECK_REL(m.mM[0], 2800 * 4.0 / 3.0 * MD__PI * R1 * R1 * R1, 1e-14, "glass element mass rho 4/3 pi R^3");
    Es = th_estar(E1, nu1, E2, nu2); Rs = R1 * R2 / (R1 + R2);
    f = md_hertz_force((md_real)-delta, m.aR[0], m.aR[1], m.aKN[0], m.aKN[1]);
    CHECK_REL(-f, 4.0 / 3.0 * Es * sqrt(Rs) * pow(delta, 1.5), 1e-13, "glass on steel: Hertz force with E* of the constants");
    CHECK(md_add_material(&m, &bad, NULL) == MD_ERR_MATERIAL && strstr(m.error, "mass rule"), "add refused: %s", m.error);
    {   /* the kind and mass rule survive a checkpoint */
        tk_mem mem = {NULL, 0};
        md_model b;
        CHECK(md_checkpoint_write(&m, tk_mem_write, &mem) == MD_OK, "write: %s", m.error);
        md_model_init(&b, NULL);
        CHECK(md_checkpoint_load_memory(&b, mem.p, mem.n) == MD_OK, "load: %s", b.error);
        back = b.Mats[0];
        CHECK(b.nMat == 2 && back.kind == MD_MATERIAL_ELASTIC && back.mass_rule == MD_MASS_SPHERE &&
              b.Mats[1].mass_rule == MD_MASS_MATDEM && back.kn == glass.kn, "materials back from the checkpoint");
        CHECK(md_material_compute(&back) == MD_OK && back.kn == glass.kn && back.mass == glass.mass,
              "recomputed from its constants: the same values");
        md_model_free(&b);
        free(mem.p);
    }
    md_model_free(&m);
}

/* Chung & Ooi (2011), benchmark tests 1 and 2, written with elastic
   materials (no aKN or mass by hand). Test 1: two identical spheres R =
   0.01 m, each at 10 m/s towards the other (20 m/s apart), glass (E 48
   GPa, nu 0.20, rho 2800) and limestone (20 GPa, 0.25, 2500). Test 2: a
   sphere R = 0.1 m at 0.2 m/s onto a rigid plane, aluminium alloy (E 70
   GPa, nu 0.30, rho 2699, the values of Kratos's replication of the
   benchmark); the plane is a wall sphere of 1e4 R and 1e6 x the modulus
   (R* and E* within 1e-4 and 1e-6 of the plane's: moves the answers by
   2e-5). Independent answers: Hertz's impact theory from the constants
   (th_hertz_theory) to 1e-3 at 100 steps per contact (the integration
   error is 6e-5 there, O(dt^2)), and the paper's curves as digitized by
   Kratos (DEM3D_chung_ooi_tests/paper_data): test 1 glass peak force 10.70
   kN and contact end 40.48 us, test 2 force 10.92 kN at 48.49 um on the
   way in; a digitized point is good to about 1 %, the tolerance there. */
static void test_chung_ooi(void)
{
    md_material glass, lime, al, rigid;
    th_impact t;
    double th[3], g1[3] = {0, 0, 0};
    int k;
    const char *what[3] = {"max overlap", "max force", "contact time"};
    TEST("Chung & Ooi tests 1 and 2 with elastic materials: Hertz theory and the paper's curves");
    md_material_init_elastic(&glass, "glass", 4.8e10, 0.20, 2800, 0.02, 0.35, MD_MASS_SPHERE);
    md_material_init_elastic(&lime, "limestone", 2.0e10, 0.25, 2500, 0.02, 0.35, MD_MASS_SPHERE);
    md_material_init_elastic(&al, "aluminium alloy", 7.0e10, 0.30, 2699, 0.2, 0.0, MD_MASS_SPHERE);
    md_material_init_elastic(&rigid, "rigid plane", 7.0e16, 0.30, 2699, 0.2, 0.0, MD_MASS_SPHERE);
    for (k = 0; k < 2; k++) { /* test 1 */
        double got[3];
        int q;
        th_impact_init(&t, k ? &lime : &glass, k ? &lime : &glass, 0.01, 0.01, 20, 0, 100);
        th_run_impact(&t);
        th_theory_of(&t, th);
        got[0] = t.dmax; got[1] = t.fmax; got[2] = t.tc;
        CHECK(t.r == MD_OK, "test 1 %s: %s", k ? "limestone" : "glass", t.error);
        for (q = 0; q < 3; q++) {
            char name[64];
            snprintf(name, sizeof name, "test 1 %s, %s", k ? "limestone" : "glass", what[q]);
            CHECK_REL(got[q], th[q], 1e-3, name);
        }
        if (k == 0) {
            memcpy(g1, got, sizeof g1);
            CHECK_REL(t.fmax, 10.70e3, 1e-2, "test 1 glass: peak force against the paper's curve");
            CHECK_REL(t.tc, 40.48e-6, 1e-2, "test 1 glass: contact time against the paper's curve");
        }
    }
    th_impact_init(&t, &al, &rigid, 0.1, 1000, 0.2, 1, 100); /* test 2 */
    t.probe = 48.486e-6;
    th_run_impact(&t);
    th_theory_of(&t, th);
    CHECK(t.r == MD_OK, "test 2: %s", t.error);
    CHECK_REL(t.dmax, th[0], 1e-3, "test 2: max overlap");
    CHECK_REL(t.fmax, th[1], 1e-3, "test 2: max force");
    CHECK_REL(t.tc, th[2], 1e-3, "test 2: contact time");
    CHECK_REL(t.f_probe, 10.92e3, 1e-2, "test 2: force at 48.49 um against the paper's curve");
    printf("    test 1 glass: %.4g um, %.4g kN, %.4g us; test 2: %.4g um, %.4g kN, %.4g us (Hertz: %.4g um, %.4g kN, %.4g us)\n",
           1e6 * g1[0], 1e-3 * g1[1], 1e6 * g1[2], 1e6 * t.dmax, 1e-3 * t.fmax, 1e6 * t.tc, 1e6 * th[0], 1e-3 * th[1], 1e6 * th[2]);
}

/* the power law b = 1.5 with the stiffness it reaches at the strain emax */
typedef struct th_power { md_power_law law; double emax; } th_power;
static void th_power_fn(void *u, const md_contact_slots *in, md_real *Fn)
{
    md_power_law_fn(&((th_power *)u)->law, in, Fn);
}
static void th_power_stiffness(void *u, const md_contact_slots *in, md_real *K)
{
    const th_power *p = (const th_power *)u;
    int k;
    for (k = 0; k < in->n; k++) /* |dFn/dXn| = c Kn b e^(b - 1) */
        K[k] = (md_real)(p->law.c * in->Kn[k] * p->law.b * pow(p->emax, p->law.b - 1));
}

/* The time step knows the law. Hertz: the Chung & Ooi test 2 impact (the
   sphere on the plane, no friction) at 25 steps per contact is refused by
   the linear element period (dT > T/12.5: the old watchdog's rule, kn of
   the linear law) and accepted now, its answers within 1e-3 of Hertz
   theory (0.6e-3, 0.9e-3, 0.8e-3 measured: the O(dt^2) integration error
   at 25 steps). The other way: a step accepted at 0.2 m/s (5 steps per
   contact) is refused at 2 m/s, where it would be 3 steps per contact and
   the contact time is off by more than 2 % (run without the watchdog); the
   same for a speed the user gives (m->impact_speed) before the impact. A
   user law (the power law b = 1.5, Hertz-like: Fn = k d^1.5, the same
   theory with k = c Kn L^-1/2) that reports its stiffness: accepted at 25
   steps per contact where the linear period refuses, within 1e-3; refused
   when it reports the stiffness of a 10x faster impact. */
static void test_law_aware_dt(void)
{
    md_material al, rigid, same;
    th_impact t;
    double th[3], dt_low;
    th_power pw;
    TEST("time step by contact law: Hertz and a user law accepted at 25 steps per contact, refused when too fast");
    md_material_init_elastic(&al, "aluminium alloy", 7.0e10, 0.30, 2699, 0.2, 0.0, MD_MASS_SPHERE);
    md_material_init_elastic(&rigid, "rigid plane", 7.0e16, 0.30, 2699, 0.2, 0.0, MD_MASS_SPHERE);
    th_impact_init(&t, &al, &rigid, 0.1, 1000, 0.2, 1, 25);
    th_run_impact(&t);
    th_theory_of(&t, th);
    CHECK(t.dt > t.period_old / 12.5, "25 steps per contact: dT %g above the linear limit %g (the old refusal)", t.dt,
          t.period_old / 12.5);
    CHECK(t.r == MD_OK, "Hertz, 25 steps per contact accepted: %s", t.error);
    CHECK_REL(t.dmax, th[0], 1e-3, "Hertz 25 steps: max overlap");
    CHECK_REL(t.fmax, th[1], 1e-3, "Hertz 25 steps: max force");
    CHECK_REL(t.tc, th[2], 1e-3, "Hertz 25 steps: contact time");
    /* the standard step: at least 16 steps per contact of the impact (t_c / 25 of a
       contact with a copy of itself, 1.5x shorter than on the plane, rounded down) */
    th_impact_init(&t, &al, &rigid, 0.1, 1000, 0.2, 1, 0);
    th_run_impact(&t);
    CHECK(t.r == MD_OK && th[2] / t.dt_used >= 16 && th[2] / t.dt_used < 25,
          "standard dT %g: %.1f steps per contact", t.dt_used, th[2] / t.dt_used);
    /* too fast */
    th_impact_init(&t, &al, &rigid, 0.1, 1000, 0.2, 1, 5);
    dt_low = t.dt;
    th_run_impact(&t);
    CHECK(t.r == MD_OK, "5 steps per contact at 0.2 m/s accepted: %s", t.error);
    th_impact_init(&t, &al, &rigid, 0.1, 1000, 2.0, 1, 0);
    t.dt = dt_low;
    th_run_impact(&t);
    CHECK(t.r == MD_ERR_UNSTABLE && strstr(t.error, "Hertz"), "the same dT at 2 m/s refused: %s", t.error);
    t.watchdog = 0;
    th_run_impact(&t);
    th_theory_of(&t, th);
    CHECK(t.r == MD_OK && fabs(t.tc / th[2] - 1) > 0.02, "at 2 m/s that dT is %.1f steps per contact, contact time "
          "off by %.2g (watchdog off)", th[2] / t.dt, t.tc / th[2] - 1);
    th_impact_init(&t, &al, &rigid, 0.1, 1000, 0.2, 1, 0);
    t.dt = dt_low;
    t.impact_speed = 2.0; /* the user expects 2 m/s: refused before any contact */
    th_run_impact(&t);
    CHECK(t.r == MD_ERR_UNSTABLE, "impact_speed 2 m/s: dT refused (%s)", t.error);
    /* a user law with its stiffness */
    md_material_init_elastic(&same, "aluminium", 7.0e10, 0.30, 2699, 0.2, 0.0, MD_MASS_SPHERE);
    pw.law.c = 1; pw.law.b = 1.5;
    th_impact_init(&t, &same, &same, 0.1, 0.1, 0.2, 1, 0);
    {   /* k = c Kn L^-1/2, Kn = kn/2: the analytic impact of Fn = k d^1.5 */
        const double Kn = same.kn * 0.5, k = pw.law.c * Kn / sqrt(0.2), ms = 2699 * 4.0 / 3.0 * MD__PI * 1e-3;
        th_hertz_theory(0.75 * k, 1.0, ms, 0.2, th); /* (4/3) E* sqrt R* = k */
        pw.emax = th[0] / 0.2;
    }
    t.law = MD_LAW_USER; t.fn = th_power_fn; t.stiff = th_power_stiffness; t.user = &pw;
    t.dt = th[2] / 25;
    th_run_impact(&t);
    CHECK(t.dt > t.period_old / 12.5, "user law, 25 steps: dT %g above the linear limit %g", t.dt, t.period_old / 12.5);
    CHECK(t.r == MD_OK, "user law with its stiffness, 25 steps per contact accepted: %s", t.error);
    CHECK_REL(t.dmax, th[0], 1e-3, "user law 25 steps: max overlap");
    CHECK_REL(t.tc, th[2], 1e-3, "user law 25 steps: contact time");
    t.stiff = NULL;
    th_run_impact(&t);
    CHECK(t.r == MD_ERR_UNSTABLE, "the same without its stiffness: the linear period refuses (%s)", t.error);
    t.stiff = th_power_stiffness;
    t.dt = th[2] / 10;
    th_run_impact(&t);
    CHECK(t.r == MD_OK, "user law, 10 steps per contact accepted: %s", t.error);
    pw.emax *= pow(10.0, 0.8); /* the strain of a 10x faster impact: (v^2)^(2/5) */
    th_run_impact(&t);
    CHECK(t.r == MD_ERR_UNSTABLE, "10 steps per contact with the stiffness of a 10x faster impact refused (%s)", t.error);
}

static void run_hard_tests(void)
{
    printf("issue 16: hard cases\n");
    test_nsearch_brute();
    test_nsearch_far_wall();
    test_material_elastic();
    test_chung_ooi();
    test_law_aware_dt();
}
