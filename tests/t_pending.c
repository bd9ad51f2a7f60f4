/* Explicit moves between steps (sections 5, 10, 11): booked before the next
   step as a step of their own, so a reset right after a move and the
   acceleration of the next step both see the moved positions. */

/* a chain of n touching actives along x (radius 5 mm, no gravity, energy
   tracked) and one wall touching the first: returns the wall's id */
static int tp_chain(md_model *m, int n)
{
    md_model_desc d = md_default_model_desc();
    md_material mat;
    md_real x[16], y[16] = {0}, z[16] = {0}, r[16];
    md_obj o, w;
    int k;
    d.gravity = 0;
    d.track_energy = 1;
    md_model_init(m, &d);
    md_material_init(&mat, "rock", 1e9, 0.2, 1e6, 1e7, 0.6, 2600, 0.01);
    md_add_material(m, &mat, NULL);
    for (k = 0; k <= n; k++) { x[k] = (md_real)(0.01 * (k + 1)); r[k] = 0.005; }
    x[n] = 0;
    o.n = n; o.x = x; o.y = y; o.z = z; o.r = r; o.groupId = NULL;
    w = o; w.n = 1; w.x = x + n; w.y = y + n; w.z = z + n; w.r = r + n;
    md_add_elements(m, &o, 0, MD_MODEL, NULL);
    md_add_elements(m, &w, 0, MD_WALL, NULL);
    md_set_standard_dt(m);
    return m->aNum - 2;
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

/* The step after a move starts from the forces at the moved positions. A
   free active pressed by a wall moved a distance delta into it (no other
   contact, no gravity) gets, in one velocity Verlet step,
   v = dt (a0 + a1) / 2 with a0 = Kn delta / m: within 1 % of a0 dt at
   T / 50 (a1 differs from a0 by the step's own travel). Before, a0 was the
   acceleration before the move (0), so v was half that. */
static void test_move_acceleration(void)
{
    md_model m;
    md_real dx[1] = {2e-6}, zero[1] = {0};
    double Kn, a0, v;
    int w;
    TEST("the step after an explicit move starts from the forces at the moved positions");
    w = tp_chain(&m, 1);
    md_step(&m, 1);
    CHECK(m.mVX[0] == 0, "at rest, touching");
    CHECK(md_move_elements(&m, 1, &w, dx, zero, zero) == MD_OK, "%s", m.error);
    CHECK(md_step(&m, 1) == MD_OK, "%s", m.error);
    Kn = (double)m.aKN[0] * m.aKN[w] / ((double)m.aKN[0] + m.aKN[w]);
    a0 = Kn * dx[0] / m.mM[0];
    v = m.mVX[0];
    CHECK(fabs(v / (a0 * m.dT) - 1) < 0.01, "v after one step %.6g m/s, a0 dT %.6g m/s", v, a0 * m.dT);
    md_model_free(&m);
}

static void run_pending_tests(void)
{
    test_move_then_reset();
    test_move_acceleration();
}
