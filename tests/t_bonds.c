/* Section 7 of matdem.h, bonds and the crack log. Independent answers: a
   bond breaks in tension at Xb = Fb / Kn and in shear at Fs0 + mu |Fn|
   (docs/model.md 3, 5 and 13), on the step predicted from the exact
   geometry; the heat booked is the elastic energy it held, worked out by
   hand (the trapezoid work of a linear spring is exact); a bar of bonds in
   series pulls at most Fb, breaks once, in tension, and then carries
   nothing. */

/* an active element (id 0) with every DOF fixed and a wall element (id 1)
   placed at offset (ox, 0, oz) from it; same material, no gravity */
static void tc_pair_on_wall(md_model *m, double ox, double oz)
{
    double R = 0.005, x0[1] = {0}, y0[1] = {0}, z0[1] = {0}, x1[1] = {ox}, z1[1] = {oz};
    int id = 0;
    tc_model(m, 0, 0, 3);
    tc_add(m, 1, x0, y0, z0, R, MD_MODEL);
    tc_add(m, 1, x1, y0, z1, R, MD_WALL);
    md_add_fix_id(m, 'X', 1, &id);
    md_add_fix_id(m, 'Y', 1, &id);
    md_add_fix_id(m, 'Z', 1, &id);
}

/* Tensile bond breaking (docs/model.md 13): a bonded pair pulled apart breaks on
   the first step its stretch Xn reaches Xb = Fb / Kn, and the heat booked is
   the elastic energy the bond then held, 1/2 Kn Xn^2; the wall's work equals
   that heat (trapezoid work of a linear spring is exact). */
static void test_tensile_break(void)
{
    md_model m;
    int wall = 1, k, kb;
    md_real dx, dy = 0, dz = 0;
    double Kn, Fb, Xb, d, heat;
    md_energies e;
    TEST("bond breaks in tension at Xb, heat = stored energy");
    tc_pair_on_wall(&m, 0.01, 0);
    CHECK(md_connect_all(&m, 1e-12) == MD_OK && md_bond_count(&m) == 1, "one bond");
    Kn = 0.5 * m.aKN[0];
    Fb = m.aBF[0];
    Xb = Fb / Kn;
    CHECK_REL(Xb, 2 * m.Mats[0].xb, 1e-12, "pair Xb = 2 xb of the element (docs/model.md 5)");
    d = Xb / 500.37; /* steps that do not land on Xb exactly */
    kb = (int)ceil(Xb / d);
    m.dT = 1e-7;
    md_energy_reset(&m);
    dx = (md_real)d;
    for (k = 1; k <= kb + 5; k++) {
        md_move_elements(&m, 1, &wall, &dx, &dy, &dz);
        md_step(&m, 1);
        if (k == kb - 1) CHECK(m.bFilter[0] == 1, "still bonded one step before");
    }
    CHECK(m.nCrack == 1, "one crack logged, got %lld", (long long)m.nCrack);
    if (m.nCrack == 1) {
        CHECK(m.cracks[0].type == MD_CRACK_TENSILE && m.cracks[0].i == 0 && m.cracks[0].j == 1,
              "tensile crack between 0 and 1");
        CHECK(m.cracks[0].step == kb - 1, "broke on step %lld, expected %d", (long long)m.cracks[0].step, kb - 1);
    }
    md_energy(&m, &e);
    /* the heat is the energy the bond held at the start of its last step,
       1/2 Kn ((kb-1) d)^2, plus the work done on it in that step, the
       trapezoid 1/2 (Kn (kb-1) d + 0) d of the force before and after
       (header manual): 1/2 Kn d^2 kb (kb - 1). 1e-9: the stretch is a sum
       of kb equal moves, rounding only */
    heat = 0.5 * Kn * d * d * kb * (kb - 1.0);
    CHECK_REL(e.heat[MD_HEAT_TENSILE], heat, 1e-9, "tensile heat");
    CHECK_REL(e.work, heat, 1e-9, "work of the moved wall");
    CHECK(fabs(e.budget) <= 1e-9 * heat, "budget %g", e.budget);
    md_model_free(&m);
}

/* Shear bond breaking: a bonded pair in compression (Fn = -Kn d0), sheared
   by moving the wall sideways, breaks on the first step |Fs| > Fs0 + mu|Fn|,
   its shear spring keeping only mu|Fn| (it turns frictional); the heat is the
   energy released, (|Fs|^2 - (mu Fn)^2) / (2 Ks). Afterwards it slides at
   |Fs| = mu |Fn|. */
static void test_shear_break(void)
{
    md_model m;
    int wall = 1, k, kb = -1;
    md_real dx, dy = 0, dz = 0;
    double R = 0.005, d0 = 3.7e-7, Kn, Ks, mu, fs0 = 1.0, u, L, Fn, cap, t, heat = 0;
    md_energies e;
    TEST("bond breaks in shear at Fs0 + mu|Fn|, then slides");
    tc_pair_on_wall(&m, 0, -(2 * R - d0));
    m.aFS0[0] = m.aFS0[1] = fs0; /* a weak bond keeps the shear tiny: n tilts < 1e-4 */
    md_connect_all(&m, 0);
    Kn = 0.5 * m.aKN[0]; Ks = 0.5 * m.aKS[0]; mu = m.aMUp[0];
    u = (fs0 + mu * Kn * d0) / Ks / 700.37;
    m.dT = 1e-7;
    md_energy_reset(&m);
    dx = (md_real)u;
    for (k = 1; k <= 1000 && kb < 0; k++) {
        md_move_elements(&m, 1, &wall, &dx, &dy, &dz);
        md_step(&m, 1);
        if (m.nCrack) kb = k;
    }
    /* predicted breaking step from the exact geometry at each step */
    for (k = 1;; k++) {
        L = sqrt((2 * R - d0) * (2 * R - d0) + (k * u) * (k * u));
        Fn = Kn * (L - 2 * R);
        cap = fs0 - mu * Fn;
        t = Ks * k * u;
        if (t > cap) break;
    }
    CHECK(kb == k, "broke on step %d, predicted %d", kb, k);
    CHECK(m.nCrack == 1 && m.cracks[0].type == MD_CRACK_SHEAR, "one shear crack");
    md_energy(&m, &e);
    /* the energy the shear spring held a step before, plus the trapezoid
       work of the breaking step (from Ks (k-1) u to the mu|Fn| it keeps),
       less the energy it keeps */
    heat = 0.5 * pow(Ks * (k - 1) * u, 2) / Ks + 0.5 * (Ks * (k - 1) * u + mu * fabs(Fn)) * u -
           0.5 * mu * mu * Fn * Fn / Ks;
    /* 1e-6: the history is projected on a plane tilted by u/h < 1e-4 rad,
       which changes |Fs| by (u/h)^2 / 2 < 1e-8 */
    CHECK_REL(e.heat[MD_HEAT_SHEAR], heat, 1e-6, "shear heat");
    for (k = 0; k < 50; k++) {
        md_move_elements(&m, 1, &wall, &dx, &dy, &dz);
        md_step(&m, 1);
    }
    {
        md_real f[3];
        double n[3] = {m.aX[1] - m.aX[0], m.aY[1] - m.aY[0], m.aZ[1] - m.aZ[0]}, L, fs, fn;
        L = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        md_slot_force(&m, 0, 0, f);
        fn = (f[0] * n[0] + f[1] * n[1] + f[2] * n[2]) / L;
        fs = sqrt(pow(f[0] - fn * n[0] / L, 2) + pow(f[1] - fn * n[1] / L, 2) + pow(f[2] - fn * n[2] / L, 2));
        fn = fabs(fn);
        CHECK(m.bFilter[0] == 0, "no longer bonded");
        CHECK_REL(fs, mu * fn, 1e-6, "sliding at mu |Fn|");
        md_energy(&m, &e);
        CHECK(e.heat[MD_HEAT_FRICTION] > 0, "friction heat after the break");
        CHECK(e.budget_relative < 1e-6, "budget closes: %g", e.budget_relative);
    }
    md_model_free(&m);
}

/* A bonded bar pulled apart: six actives in a row between two walls, all
   bonded, one wall pulled away slowly. The bonds are in series, so the pulled
   wall feels the bar's tension until a bond reaches its breaking force
   Fb = min(aBF_i, aBF_j) (docs/model.md 3): the largest pull it ever feels is Fb
   less at most the tension added in a step; then the crack is logged once,
   as tensile, and the broken slot and its mirror carry nothing. */
static void test_bar_breaks(void)
{
    md_model m;
    const double R = 0.005, d = 2 * R, pull = 2e-9;
    double x[6], y[6] = {0, 0, 0, 0, 0, 0}, z[6] = {0, 0, 0, 0, 0, 0}, peak = 0, Fb, Kn;
    int e, steps = 0, wall, s, broken = 0;
    md_real fx[9], fy[9], fz[9];
    TEST("bonded bar under tension: pull peaks at Fb, one tensile crack, then no force");
    tc_model(&m, 0, 0, 3);
    x[0] = 0; x[1] = 7 * d;
    tc_add(&m, 2, x, y, z, R, MD_WALL);
    for (e = 0; e < 6; e++) x[e] = (e + 1) * d;
    tc_add(&m, 6, x, y, z, R, MD_MODEL);
    CHECK(m.mNum == 6 && m.aNum == 9, "6 actives and 2 walls, got %d, %d", m.mNum, m.aNum);
    md_connect_all(&m, 1e-9);
    CHECK(md_bond_count(&m) == 7, "7 bonds, got %lld", (long long)md_bond_count(&m));
    md_set_standard_dt(&m);
    wall = 7; /* the wall at x = 7 d */
    Fb = m.aBF[0];
    Kn = 0.5 * m.aKN[0];
    while (m.nCrack == 0 && steps < 400000) {
        md_real dx = pull, dy = 0, dz = 0;
        md_move_elements(&m, 1, &wall, &dx, &dy, &dz);
        md_step(&m, 1);
        md_element_contact_force(&m, fx, fy, fz);
        if (m.nCrack == 0 && fx[wall] < -peak) peak = -fx[wall]; /* the bar pulls it back, -x */
        steps++;
    }
    CHECK(m.nCrack == 1 && m.cracks[0].type == MD_CRACK_TENSILE, "one tensile crack, got %lld (after %d steps)",
          (long long)m.nCrack, steps);
    /* one step adds at most Kn * pull of stretch to a bond (all of the pull
       lands on the end bond first); 20 such steps cover the ringing of a
       bar pulled at constant speed */
    CHECK(peak <= Fb && peak >= Fb - 20 * Kn * pull, "peak pull %.6g N, Fb %.6g N (step %.3g N)", peak, Fb,
          Kn * pull);
    for (e = 0; e < m.mNum; e++)
        for (s = 0; s < m.nCol; s++) {
            size_t a = (size_t)e * m.nCol + s;
            if (m.nBall[a] == m.aNum - 1 || m.bFilter[a]) continue;
            broken++;
            CHECK(m.nFnX[a] >= 0 || m.cFilter[a], "broken slot (%d, %d) still in tension", e, m.nBall[a]);
        }
    CHECK(broken >= 1, "no unbonded slot after the crack");
    md_model_free(&m);
}

static void run_bonds_tests(void)
{
    printf("7. bonds and the crack log\n");
    test_tensile_break();
    test_shear_break();
    test_bar_breaks();
}
