/* Section 11 of matdem.h, energy bookkeeping: kinetic + gravity + elastic +
   heats - external work stays at its start. Independent answers:
   velocity Verlet's energy error scales as dt^2 (x4 when dt doubles) and
   does not drift (docs/model.md 13); a damped heap closes its budget to
   1e-3; an explicit move rounded away books exactly zero work (found in
   the speed-against-error work, tools/sweep.c, docs/speed_vs_error.md). */

/* max |E - E0| of a kicked bonded FCC block over t_end with step dt, and
   the same over the first and last tenth of the run */
static void tc_energy_run(double dt, double t_end, double *err, double *first, double *last)
{
    md_model m;
    md_energies e;
    unsigned seed = 7;
    int i;
    int64_t k, n = (int64_t)(t_end / dt + 0.5);
    tc_model(&m, 0, 0, 3);
    tc_fcc(&m, 2, MD_MODEL);
    md_connect_all(&m, 1e-12);
    for (i = 0; i < m.mNum; i++) {
        m.mVX[i] = (md_real)(1e-3 * tc_rand(&seed));
        m.mVY[i] = (md_real)(1e-3 * tc_rand(&seed));
        m.mVZ[i] = (md_real)(1e-3 * tc_rand(&seed));
    }
    m.dT = dt;
    md_energy_reset(&m);
    *err = *first = *last = 0;
    for (k = 0; k < n; k++) {
        double d;
        md_step(&m, 1);
        if (k % 10) continue;
        md_energy(&m, &e);
        d = fabs(e.budget) / m.energy0;
        if (d > *err) *err = d;
        if (k < n / 10 && d > *first) *first = d;
        if (k >= n - n / 10 && d > *last) *last = d;
    }
    CHECK(m.nCrack == 0, "no bond broke (%lld)", (long long)m.nCrack);
    md_model_free(&m);
}

/* Energy conservation (docs/model.md 13): a kicked bonded lattice, no damping,
   keeps its total energy to an error that oscillates with amplitude ~ dt^2
   (x4 when dt doubles) and does not drift. */
static void test_energy_dt2(void)
{
    md_model m;
    double dts, e1, e2, f1, l1, f2, l2;
    TEST("bonded block: energy error ~ dt^2, no drift");
    tc_model(&m, 0, 0, 3);
    tc_fcc(&m, 1, MD_MODEL);
    dts = md_standard_dt(&m);
    md_model_free(&m);
    tc_energy_run(dts, 20000 * dts, &e1, &f1, &l1);
    tc_energy_run(dts / 2, 20000 * dts, &e2, &f2, &l2);
    /* the ratio of two dt^2 amplitudes is 4; the sampled maximum of an
       oscillating error moves it by some 10 % */
    CHECK(e1 / e2 > 3.4 && e1 / e2 < 4.6, "error ratio for dt and dt/2: %.3f (errors %.3g, %.3g)", e1 / e2, e1, e2);
    CHECK(e1 < 1e-2, "error at the standard dt %.3g", e1);
    /* no drift: the envelope at the end is the envelope at the start */
    CHECK(l1 < 1.3 * f1 && l2 < 1.3 * f2, "envelopes first/last tenth %.3g/%.3g and %.3g/%.3g", f1, l1, f2, l2);
    tc_energy_run(dts, 1e6 * dts, &e1, &f1, &l1);
    CHECK(l1 < 1.3 * f1, "1e6 steps: envelope first tenth %.3g, last tenth %.3g", f1, l1);
}

/* A dissipative run closes its energy budget: kinetic + gravity + elastic +
   heats - external work = initial, to 1e-3 relative (docs/model.md 13). */
static void test_damped_budget(void)
{
    md_model m;
    md_energies e;
    TEST("damped heap closes its energy budget to 1e-3");
    tc_heap(&m, 5, 0.003);
    md_set_standard_dt(&m);
    md_energy_reset(&m);
    md_step(&m, 40000);
    md_energy(&m, &e);
    CHECK(e.heat[MD_HEAT_VISCOUS] > 0 && e.heat[MD_HEAT_FRICTION] > 0, "viscous %g and friction %g heat",
          e.heat[MD_HEAT_VISCOUS], e.heat[MD_HEAT_FRICTION]);
    CHECK(e.gravity < 0, "the heap fell: gravity energy %g", e.gravity);
    CHECK(e.budget_relative < 1e-3, "budget %g of %g J", e.budget, e.scale);
    md_model_free(&m);
}

/* An explicit move books the displacement the position really made. A move
   below half an ulp of the coordinate is rounded away (with float positions
   that is any per-step platen move under ~2e-9 m at 4 cm from the origin);
   then it must book no work and no shear increment either. Here in double:
   a wall at x = 1 m pressing a fixed active element, moved 1000 times by
   1e-17 m (ulp(1) = 2.2e-16): nothing moves, so the work must be exactly 0
   (before the fix it was F x 1e-14 m) and the budget closed. */
static void test_move_rounded_away(void)
{
    md_model m;
    md_energies e;
    double x0[1] = {1.0}, x1[1] = {1.0 + 0.0099}, y[1] = {0}, z[1] = {0};
    md_real dx = (md_real)1e-17, dy = 0, dz = 0;
    int id = 0, wall, k;
    TEST("explicit move rounded away books no work");
    tc_model(&m, 0, 0, 3);
    tc_add(&m, 1, x0, y, z, 0.005, MD_MODEL);
    tc_add(&m, 1, x1, y, z, 0.005, MD_WALL);
    md_add_fix_id(&m, 'X', 1, &id);
    md_add_fix_id(&m, 'Y', 1, &id);
    md_add_fix_id(&m, 'Z', 1, &id);
    wall = 1;
    md_set_standard_dt(&m);
    md_step(&m, 1);
    md_energy_reset(&m);
    for (k = 0; k < 1000; k++) md_move_elements(&m, 1, &wall, &dx, &dy, &dz);
    CHECK(m.aX[wall] == (md_real)x1[0], "the wall did not move (x - x0 = %g)", (double)(m.aX[wall] - (md_real)x1[0]));
    md_step(&m, 1);
    md_energy(&m, &e);
    CHECK(e.work == 0, "work of a move that did not happen: %g J (elastic %g J)", e.work, e.elastic);
    CHECK(e.budget_relative < 1e-12, "budget %g", e.budget_relative);
    md_model_free(&m);
}

/* The budget after a reset right after a move. Independent answer: the
   same run with the reset before the move books the move's work W, and
   its reference energy is lower by exactly W (the trapezoid of a linear
   spring is exact), so the two budgets must agree to rounding: 1e-9 of the
   scale leaves room for the sums' rounding. Before, the reset after the
   move kept W pending and booked it afterwards: a budget error of W, a
   third of the scale here. */
static void test_move_then_reset(void)
{
    md_model a, b;
    md_energies ea, eb;
    md_real dx[1] = {1e-5}, zero[1] = {0};
    int wa, wb;
    TEST("explicit move, then md_energy_reset: the budget closes as with the reset before the move (1e-9)");
    wa = tp_chain(&a, 5);
    wb = tp_chain(&b, 5);
    md_step(&a, 10); md_step(&b, 10);
    md_energy_reset(&a);                                 /* a: reset, move */
    CHECK(md_move_elements(&a, 1, &wa, dx, zero, zero) == MD_OK, "%s", a.error);
    CHECK(md_move_elements(&b, 1, &wb, dx, zero, zero) == MD_OK, "%s", b.error);
    CHECK(md_energy_reset(&b) == MD_OK, "reset after the move: %s", b.error); /* b: move, reset */
    md_step(&a, 300); md_step(&b, 300);
    md_energy(&a, &ea); md_energy(&b, &eb);
    CHECK(ea.work > 0.2 * ea.scale, "the move did work on the chain (%g J of %g J)", ea.work, ea.scale);
    CHECK(fabs(eb.work) < 1e-12 * eb.scale, "no work booked after the reset (%g J)", eb.work);
    CHECK(fabs(ea.budget - eb.budget) <= 1e-9 * ea.scale, "budgets %.6e J (reset, move) and %.6e J (move, reset)",
          ea.budget, eb.budget);
    CHECK(a.aX[0] == b.aX[0] && a.mVX[4] == b.mVX[4], "the two runs move alike");
    md_model_free(&a); md_model_free(&b);
}

/* An explicit move of an element into a plane wall: its work is booked
   as for a pair. Independent answer: pressing a free ball into the floor
   by delta (no gravity, linear law) stores (1/2) Kn delta^2, Kn = kn / 2,
   all of it done by the move (exact for the trapezoid of a linear
   spring: 1e-12); and a reset right after the move gives the budget of a
   reset before it (1e-9 of the scale, as for pairs). */
static void test_plane_move_work(void)
{
    md_model a, b;
    md_energies ea, eb;
    const double o[3] = {0, 0, 0}, up[3] = {0, 0, 1};
    double x[1] = {0}, y[1] = {0}, z[1] = {0.005};
    const int id[1] = {0};
    const md_real d[1] = {-2e-6}, zero[1] = {0};
    md_model *mm[2];
    int k;
    TEST("plane wall: an explicit move into it books (1/2) Kn delta^2 of work; reset after the move closes the budget");
    mm[0] = &a; mm[1] = &b;
    for (k = 0; k < 2; k++) {
        tc_model(mm[k], 0, 0, 3);
        tc_add(mm[k], 1, x, y, z, 0.005, MD_MODEL);
        md_add_plane(mm[k], o, up, 0, NULL);
        md_set_standard_dt(mm[k]);
        md_step(mm[k], 1);
    }
    md_energy_reset(&a);
    CHECK(md_move_elements(&a, 1, id, zero, zero, d) == MD_OK && md_move_elements(&b, 1, id, zero, zero, d) == MD_OK,
          "moves: %s", a.error);
    md_energy_reset(&b);
    md_step(&a, 200); md_step(&b, 200);
    md_energy(&a, &ea); md_energy(&b, &eb);
    CHECK_REL(ea.work, 0.25 * a.aKN[0] * 4e-12, 1e-12, "the move's work, (1/2) (kn/2) delta^2");
    CHECK(fabs(ea.budget - eb.budget) <= 1e-9 * ea.scale && ea.budget_relative < 1e-3,
          "budgets %.6e J (reset, move) and %.6e J (move, reset), relative %.2e", ea.budget, eb.budget, ea.budget_relative);
    md_model_free(&a); md_model_free(&b);
}

/* md_energy_reset right after elements are added, before any step or
   neighbour build: the overlap they start with is elastic energy, (1/2) Kn
   delta^2 (Kn = kn / 2, linear spring; to the rounding of the positions:
   1e-9), and the budget then closes over the bounce (1e-3: the time step's
   error). Before,
   the rows did not exist yet and energy0 left it out. */
static void test_reset_before_rows(void)
{
    md_model m;
    md_energies e;
    double x[2] = {0, 0.0099}, y[2] = {0, 0}, z[2] = {0, 0};
    TEST("md_energy_reset before the first step counts the initial overlap's energy");
    tc_model(&m, 0, 0, 3);
    tc_add(&m, 2, x, y, z, 0.005, MD_MODEL);
    CHECK(md_energy_reset(&m) == MD_OK, "%s", m.error);
    CHECK_REL(m.energy0, 0.5 * (0.5 * m.aKN[0]) * 1e-4 * 1e-4, 1e-9, "energy0 = (1/2) Kn delta^2");
    md_set_standard_dt(&m);
    md_step(&m, 2000);
    md_energy(&m, &e);
    CHECK(e.budget_relative < 1e-3, "budget after the bounce %g", e.budget_relative);
    md_model_free(&m);
}

static void run_energy_tests(void)
{
    printf("11. energy bookkeeping\n");
    test_energy_dt2();
    test_damped_budget();
    test_move_rounded_away();
    test_move_then_reset();
    test_plane_move_work();
    test_reset_before_rows();
}
