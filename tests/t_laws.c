/* Section 8 of matdem.h, contact laws (linear, Hertz, user callback) and the
   time step by law. Independent answers: Hertz's impact theory (Johnson
   1985, 11.4; docs/model.md 13) for the largest overlap, force and contact
   time; the Chung & Ooi (2011) benchmark tests 1 and 2 with elastic
   materials, against that theory and the paper's curves as digitized by
   Kratos; the linear law written as a callback must give the built-in
   bits; a power law conserves kinetic + elastic energy, the elastic part
   its integrated work; a step too long for the law is refused. */

/* Hertz constants of a pair (docs/model.md 4): E* and R* */
static void tk_hertz_pair(const md_model *m, int i, int j, double *Es, double *Rs)
{
    double Ei = m->aKN[i] / (MD__PI * m->aR[i]), Ej = m->aKN[j] / (MD__PI * m->aR[j]);
    *Es = Ei * Ej / (Ei + Ej);
    *Rs = m->aR[i] * m->aR[j] / (m->aR[i] + m->aR[j]);
}

/* One Hertz impact at relative speed v0, the element against element 1 (an
   active of equal mass, or a wall). Measures max overlap, max |Fn| and the
   contact duration (crossings of Xn = 0 interpolated linearly in time), and
   the largest error of kinetic + elastic energy over the contact. */
static void tk_hertz_impact(int wall, double v0, int steps_per_contact, double *got, double *want, double *energy_err)
{
    md_model m;
    double R = 0.005, x0[1] = {0}, x1[1] = {2 * R + 1e-5}, y[1] = {0}, z[1] = {0};
    double Es, Rs, ms, tc, delta, Fmax, t_in = -1, t_out = -1, gprev = 0, tprev = 0, maxov = 0, maxf = 0, e0 = 0;
    int64_t s;
    md_energies en;
    tc_model(&m, 0, 0, 3);
    tc_add(&m, 1, x0, y, z, R, MD_MODEL);
    tc_add(&m, 1, x1, y, z, R, wall ? MD_WALL : MD_MODEL);
    md_set_contact_law(&m, MD_LAW_HERTZ, NULL, NULL);
    tk_hertz_pair(&m, 0, 1, &Es, &Rs);
    ms = wall ? m.mM[0] : 0.5 * m.mM[0];
    if (wall) m.mVX[0] = v0;
    else { m.mVX[0] = v0 / 2; m.mVX[1] = -v0 / 2; }
    delta = pow(15 * ms * v0 * v0 / (16 * Es * sqrt(Rs)), 0.4);
    tc = 2.868 * pow(ms * ms / (Rs * Es * Es * v0), 0.2);
    Fmax = 0.5 * ms * v0 * v0 / (0.4 * delta);
    m.dT = tc / steps_per_contact;
    md_energy(&m, &en);
    e0 = en.kinetic + en.elastic;
    *energy_err = 0;
    md_set_nearby_ball(&m);
    gprev = md__slot_gap(&m, 0, 0);
    for (s = 0; s < 100L * steps_per_contact && t_out < 0; s++) {
        double g;
        md_step(&m, 1);
        g = md__slot_gap(&m, 0, 0);
        if (t_in < 0 && g < 0) t_in = tprev + m.dT * gprev / (gprev - g);
        if (t_in >= 0 && gprev < 0 && g >= 0) t_out = tprev + m.dT * gprev / (gprev - g);
        if (-g > maxov) maxov = -g;
        if (fabs(tcx_fn(&m, 0, 0)) > maxf) maxf = fabs(tcx_fn(&m, 0, 0));
        if (t_in >= 0) {
            md_energy(&m, &en);
            if (fabs(en.kinetic + en.elastic - e0) / e0 > *energy_err) *energy_err = fabs(en.kinetic + en.elastic - e0) / e0;
        }
        gprev = g; tprev = m.time;
    }
    got[0] = maxov; got[1] = maxf; got[2] = t_out - t_in;
    want[0] = delta; want[1] = Fmax; want[2] = tc;
    md_model_free(&m);
}

/* Hertz impact (docs/model.md 13): max overlap (15 m* v0^2 / (16 E* sqrt R*))^(2/5),
   duration 2.868 (m*^2 / (R* E*^2 v0))^(1/5), max force from 1/2 m* v0^2 =
   0.4 Fmax delta; each within 0.1 % at 50 steps per contact. The energy check
   shows the law's potential (2/5)|Fn||Xn|: velocity Verlet holds the total
   to O(dt^2), 1e-3 at 50 steps. */
static void test_hertz_impact(void)
{
    const char *what[3] = {"max overlap", "max force", "contact duration"};
    int wall, k;
    TEST("Hertz impact: sphere on sphere and sphere on wall against the analytic answer");
    for (wall = 0; wall < 2; wall++) {
        double got[3], want[3], eerr;
        char name[64];
        tk_hertz_impact(wall, 0.5, 50, got, want, &eerr);
        for (k = 0; k < 3; k++) {
            snprintf(name, sizeof name, "%s %s", wall ? "on wall:" : "two spheres:", what[k]);
            CHECK_REL(got[k], want[k], 1e-3, name);
        }
        CHECK(eerr < 1e-3, "%s energy error %.3g over the contact", wall ? "wall" : "spheres", eerr);
    }
}

/* a small bonded, sheared, gravitating scene on a floor, kicked, some bonds
   breaking: the same steps under two laws must give the same bits */
static void tcx_scene(md_model *m, int law, md_contact_fn fn, void *user, int ref)
{
    md_model_desc d = md_default_model_desc();
    md_material mat = tc_rock();
    md_real X[64], Y[64], Z[64], Rr[64], fx[16], fy[16], fz[16], fr[16];
    md_obj o = {0, X, Y, Z, Rr, NULL}, f = {0, fx, fy, fz, fr, NULL};
    int a, b, c, id;
    double R = 0.005;
    d.gravity = 9.8; d.damping_rate = 0.02;
    md_model_init(m, &d);
    md_add_material(m, &mat, &id);
    for (c = 0; c < 3; c++)
        for (b = 0; b < 3; b++)
            for (a = 0; a < 4; a++) {
                X[o.n] = (md_real)(a * 1.98 * R); Y[o.n] = (md_real)(b * 1.98 * R);
                Z[o.n] = (md_real)(2 * R + c * 1.98 * R); Rr[o.n] = (md_real)R; o.n++;
            }
    for (b = 0; b < 4; b++)
        for (a = 0; a < 4; a++) {
            fx[f.n] = (md_real)(a * 2 * R); fy[f.n] = (md_real)(b * 2 * R); fz[f.n] = 0; fr[f.n] = (md_real)R; f.n++;
        }
    md_add_elements(m, &o, id, MD_MODEL, NULL);
    md_add_elements(m, &f, id, MD_WALL, NULL);
    md_connect_all(m, 0);
    for (a = 0; a < 12; a++) m->aBF[a] *= 1e-3; /* weak bonds in the bottom layer break */
    md_set_contact_law(m, law, fn, user);
    md_set_standard_dt(m);
    m->reference_kernel = ref;
    for (a = 0; a < m->mNum; a++) { m->mVX[a] = (md_real)(0.05 * (a % 5) - 0.1); m->mVZ[a] = (md_real)(-0.02 * (a % 3)); }
}

static void test_user_law(void)
{
    int ref;
    TEST("user contact law: the linear law as a callback gives the built-in bits");
    for (ref = 0; ref < 2; ref++) {
        md_model a, b;
        tcx_scene(&a, MD_LAW_LINEAR, NULL, NULL, ref);
        tcx_scene(&b, MD_LAW_USER, tk_linear_fn, NULL, ref);
        md_step(&a, 3000);
        md_step(&b, 3000);
        CHECK(tk_same_bits(&a, &b), "%s kernel: callback and built-in linear differ", ref ? "reference" : "fast");
        CHECK(a.nCrack > 0, "the scene breaks bonds (%lld cracks)", (long long)a.nCrack);
        md_model_free(&a); md_model_free(&b);
    }
    {   /* Hertz: reference and fast kernel agree bit for bit */
        md_model a, b;
        tcx_scene(&a, MD_LAW_HERTZ, NULL, NULL, 0);
        tcx_scene(&b, MD_LAW_HERTZ, NULL, NULL, 1);
        md_step(&a, 3000);
        md_step(&b, 3000);
        CHECK(tk_same_bits(&a, &b), "Hertz: fast and reference kernel differ");
        md_model_free(&a); md_model_free(&b);
    }
    {   /* refusals leave the law as it was */
        md_model a;
        tc_model(&a, 0, 0, 3);
        CHECK(md_set_contact_law(&a, 7, NULL, NULL) == MD_ERR_ARG && a.contact_law == MD_LAW_LINEAR, "unknown law refused");
        CHECK(md_set_contact_law(&a, MD_LAW_USER, NULL, NULL) == MD_ERR_ARG, "user law without a callback refused");
        CHECK(md_set_contact_law(&a, MD_LAW_HERTZ, tk_linear_fn, NULL) == MD_ERR_ARG, "callback with Hertz refused");
        md_model_free(&a);
    }
}

/* A power law Fn = c Kn (Ri + Rj) sign(e)|e|^b as a callback (MatDEM's shipped
   example). b = 1.5 behaves like a Hertz law: the impact conserves kinetic +
   elastic energy, the elastic part being the numerically integrated work
   (its quadrature error is far below the O(dt^2) Verlet error of 1e-3). */
static void test_power_law(void)
{
    md_model m;
    md_power_law p = {1.0, 1.5};
    double R = 0.005, x[2] = {0, 2 * R + 1e-5}, y[2] = {0, 0}, z[2] = {0, 0}, e0, err = 0, k, ms;
    md_energies en;
    int s, touched = 0;
    TEST("user power law: energy of the integrated work is conserved in an impact");
    tc_model(&m, 0, 0, 3);
    tc_add(&m, 2, x, y, z, R, MD_MODEL);
    CHECK(md_set_contact_law(&m, MD_LAW_USER, md_power_law_fn, &p) == MD_OK, "set power law");
    m.mVX[0] = 0.25; m.mVX[1] = -0.25;
    k = 0.5 * m.aKN[0]; ms = 0.5 * m.mM[0];
    m.dT = MD__PI * sqrt(ms / k) / 100; /* the contact lasts longer than the linear one */
    md_energy(&m, &en);
    e0 = en.kinetic;
    for (s = 0; s < 20000; s++) {
        md_step(&m, 1);
        if (m.cFilter[0]) touched++;
        md_energy(&m, &en);
        if (fabs(en.kinetic + en.elastic - e0) / e0 > err) err = fabs(en.kinetic + en.elastic - e0) / e0;
        if (touched && !m.cFilter[0]) break;
    }
    CHECK(touched > 50, "contact lasted %d steps", touched);
    CHECK(err < 1e-3, "energy error %.3g", err);
    CHECK(fabs(m.mVX[1] - m.mVX[0] - 0.5) < 1e-4, "restitution 1: relative speed %.8f", m.mVX[1] - m.mVX[0]);
    md_model_free(&m);
}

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

/* Chung & Ooi (2011) test 2 on a plane wall: the aluminium sphere (E 70
   GPa, nu 0.3, R 0.1 m, 0.2 m/s) against a rigid plane (md_add_plane of a
   material 1e6 x stiffer), no friction. Hertz theory (Johnson 1985 11.4;
   E* = E / (1 - nu^2) of the sphere, R* = R, m* = m): max overlap
   (15 m v^2 / (16 E* sqrt R))^(2/5), max force (4/3) E* sqrt(R) d^1.5,
   contact time 2.87 (m^2 / (R E*^2 v))^(1/5). At T/1000 (dT / 20) the
   integration error is below 1e-5 (1e-6 measured); the contact time is
   counted in whole steps, 1.5e-6 s of 7.3e-4 s: 5e-3 covers the count and
   the theory's rounded 2.87. The paper's curve: 11.37 kN peak. */
static void test_plane_hertz(void)
{
    md_model m;
    md_model_desc d = md_default_model_desc();
    md_material al, rigid;
    md_real x[1] = {0}, y[1] = {0}, z[1] = {(md_real)(0.1 + 1e-7)}, r[1] = {0.1};
    md_obj o = {1, x, y, z, r, NULL};
    const double p0[3] = {0, 0, 0}, nn[3] = {0, 0, 1}, v = 0.2;
    double f[3], dmax = 0, fmax = 0, tc = 0, Es, M, dth;
    int k, ia, ir, bad = 0;
    TEST("plane wall, Hertz: Chung & Ooi test 2 (a sphere on a rigid plane) against Hertz theory");
    d.gravity = 0; d.shear = 0;
    md_model_init(&m, &d);
    md_material_init_elastic(&al, "al", 7.0e10, 0.30, 2699, 0.2, 0.0, MD_MASS_SPHERE);
    md_material_init_elastic(&rigid, "rigid", 7.0e16, 0.30, 2699, 0.2, 0.0, MD_MASS_SPHERE);
    md_add_material(&m, &al, &ia);
    md_add_material(&m, &rigid, &ir);
    md_add_elements(&m, &o, ia, MD_MODEL, NULL);
    md_set_contact_law(&m, MD_LAW_HERTZ, NULL, NULL);
    CHECK(md_add_plane(&m, p0, nn, ir, NULL) == MD_OK, "%s", m.error);
    m.mVZ[0] = (md_real)-v;
    m.impact_speed = v;
    md_set_standard_dt(&m);
    m.dT /= 20;
    for (k = 0; k < 400000 && !(tc > 0 && m.aZ[0] > 0.1); k++) {
        bad |= md_step(&m, 1) != MD_OK;
        if (m.aZ[0] < 0.1) {
            tc += m.dT;
            if (0.1 - m.aZ[0] > dmax) dmax = 0.1 - m.aZ[0];
            md_plane_force(&m, 0, f);
            if (-f[2] > fmax) fmax = -f[2];
        }
    }
    CHECK(!bad, "stepped: %s", m.error);
    Es = th_estar(7.0e10, 0.30, 7.0e16, 0.30);
    M = 2699 * 4.0 / 3.0 * MD__PI * 0.001;
    dth = pow(15 * M * v * v / (16 * Es * sqrt(0.1)), 0.4);
    CHECK_REL(m.mM[0], M, 1e-12, "sphere mass");
    CHECK_REL(dmax, dth, 1e-5, "max overlap");
    CHECK_REL(fmax, 4.0 / 3.0 * Es * sqrt(0.1) * pow(dth, 1.5), 1e-5, "max force");
    CHECK_REL(tc, 2.87 * pow(M * M / (0.1 * Es * Es * v), 0.2), 5e-3, "contact time");
    CHECK_REL(fmax, 11.37e3, 1e-2, "peak force against the paper's curve");
    CHECK(m.mVZ[0] > 0 && fabs(m.mVZ[0] / v - 1) < 1e-4, "rebounds at %g m/s (elastic)", (double)m.mVZ[0]);
    md_model_free(&m);
}

static void run_laws_tests(void)
{
    printf("8. contact laws\n");
    test_hertz_impact();
    test_user_law();
    test_power_law();
    test_chung_ooi();
    test_law_aware_dt();
    test_plane_hertz();
}
