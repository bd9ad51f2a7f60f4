/* Core tests (issue: elements, neighbour matrix, linear bonded law,
   Verlet stepping, energies). Answers from ../shared/VALIDATION.md. */

/* a test material: rock-like, 1 cm elements */
static md_material tc_rock(void)
{
    md_material mat;
    md_material_init(&mat, "rock", 1e9, 0.2, 1e6, 1e7, 0.6, 2600, 0.01);
    return mat;
}

/* a model with one material, given gravity and damping */
static int tc_model(md_model *m, double g, double vRate, int dims)
{
    md_model_desc d = md_default_model_desc();
    md_material mat = tc_rock();
    int id;
    d.gravity = g;
    d.damping_rate = vRate;
    d.dims = dims;
    if (md_model_init(m, &d) != MD_OK) return -1;
    if (md_add_material(m, &mat, &id) != MD_OK) return -1;
    return id;
}

static md_result tc_add(md_model *m, int n, const double *x, const double *y, const double *z,
                        double r, md_kind kind)
{
    md_real X[64], Y[64], Z[64], R[64];
    md_obj o;
    int e;
    for (e = 0; e < n; e++) { X[e] = x[e]; Y[e] = y[e]; Z[e] = z[e]; R[e] = r; }
    o.n = n; o.x = X; o.y = Y; o.z = Z; o.r = R; o.groupId = NULL;
    return md_add_elements(m, &o, 0, kind, NULL);
}

/* TwoBalls (MatDEM's smallest unit test): two actives side by side, each on
   its own wall element. Numbering, rows, padding; at rest under gravity each
   ball sinks into its wall by m g / Kn (Kn = kn/2, equal springs in series)
   and the wall feels -m g. */
static void test_two_balls(void)
{
    md_model m;
    double R = 0.005, x[2] = {0, 2 * R}, y[2] = {0, 0}, zb[2] = {2 * R, 2 * R}, zw[2] = {0, 0};
    md_real fx[5], fy[5], fz[5];
    double g = 9.8, Kn, sink;
    TEST("TwoBalls: numbering, rows and rest on walls");
    tc_model(&m, g, 0.5, 3);
    CHECK(tc_add(&m, 2, x, y, zw, R, MD_WALL) == MD_OK, "add walls: %s", m.error);
    CHECK(tc_add(&m, 2, x, y, zb, R, MD_MODEL) == MD_OK, "add balls: %s", m.error);
    CHECK(m.mNum == 2 && m.aNum == 5, "mNum %d aNum %d, expected 2 and 5", m.mNum, m.aNum);
    /* the walls were added first, yet actives come first: walls now 2 and 3 */
    CHECK(m.aZ[0] == 2 * R && m.aZ[2] == 0 && m.aZ[3] == 0, "walls renumbered after the actives");
    CHECK(md_set_nearby_ball(&m) == MD_OK, "build nBall");
    CHECK(m.nCol == 2, "row width %d, expected 2", m.nCol);
    CHECK(m.nBall[0] == 1 && m.nBall[1] == 2 && m.nBall[2] == 0 && m.nBall[3] == 3, "rows [1 2] and [0 3]");
    md_set_standard_dt(&m);
    md_step(&m, 20000);
    Kn = 0.5 * m.aKN[0];
    sink = 2 * R - (m.aZ[0] - m.aZ[2]);
    /* damped to rest (vRate 0.5, 20000 steps = hundreds of periods). The sink
       (1.5e-9 m) is read off positions near 1e-2 m whose rounding is 2e-18 m,
       about 1e-9 of the sink per operation: 1e-6 leaves room for that */
    CHECK_REL(sink, m.mM[0] * g / Kn, 1e-6, "sink into the wall");
    md_element_contact_force(&m, fx, fy, fz);
    CHECK_REL(fz[2], -m.mM[0] * g, 1e-6, "force on wall 2");
    CHECK_REL(fz[3], -m.mM[1] * g, 1e-6, "force on wall 3");
    CHECK(fabs(m.aX[1] - m.aX[0] - 2 * R) < 1e-12, "balls side by side stay touching, no force");
    md_model_free(&m);
}

/* Linear normal impact, no damping: contact lasts pi sqrt(m* / k) whatever the
   speed, restitution 1. VALIDATION.md: with >= 50 steps per contact
   |e - 1| <= 1e-4 and the duration within one dt. */
static void test_linear_impact(void)
{
    const double speeds[2] = {0.1, 2.0};
    int v;
    TEST("linear impact: duration pi sqrt(m*/k), restitution 1");
    for (v = 0; v < 2; v++) {
        md_model m;
        double R = 0.005, x[2] = {0, 2 * R + 1e-4}, y[2] = {0, 0}, z[2] = {0, 0};
        double k, ms, tc, t_in = -1, t_out = -1, e, v0 = speeds[v];
        int64_t s;
        tc_model(&m, 0, 0, 3);
        tc_add(&m, 2, x, y, z, R, MD_MODEL);
        m.mVX[0] = v0 / 2; m.mVX[1] = -v0 / 2;
        k = 0.5 * m.aKN[0];
        ms = 0.5 * m.mM[0];
        tc = MD__PI * sqrt(ms / k);
        m.dT = tc / 200; /* 200 steps per contact */
        for (s = 0; s < 400000 && t_out < 0; s++) {
            md_step(&m, 1);
            if (t_in < 0 && m.cFilter[0]) t_in = m.time;
            if (t_in >= 0 && !m.cFilter[0]) t_out = m.time;
        }
        e = (m.mVX[1] - m.mVX[0]) / v0;
        CHECK(fabs(e - 1) <= 1e-4, "speed %g: restitution %.8f", v0, e);
        CHECK(fabs((t_out - t_in) - tc) <= m.dT, "speed %g: duration %.6g, expected %.6g (dt %.3g)", v0,
              t_out - t_in, tc, m.dT);
        md_model_free(&m);
    }
}

static void run_core_tests(void)
{
    printf("core\n");
    test_two_balls();
    test_linear_impact();
}
