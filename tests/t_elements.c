/* Sections 4 and 5 of matdem.h, the model and its elements: numbering
   (actives before walls), rows, renumbering between active and wall, fixed
   DOF, refused inputs. Independent answers: MatDEM's TwoBalls test (a ball
   at rest sinks m g / Kn into its wall, which feels -m g), free fall
   z = -g t^2 / 2 (exact for velocity Verlet), a fixed active that must act
   as a wall (the same positions to 1e-12), and a checksum of the model that
   every refusal must leave as it was. */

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

/* Fixed DOF: a fixed direction gets no velocity or acceleration, the free
   ones fall freely (z = -g t^2 / 2), an explicit move still moves it. */
static void test_fixed_dof(void)
{
    md_model m;
    double x[1] = {0}, y[1] = {0}, z[1] = {0}, g = 9.8, t;
    int id = 0;
    md_real dx = 0.001, dy = 0, dz = 0;
    TEST("fixed DOF");
    tc_model(&m, g, 0, 3);
    tc_add(&m, 1, x, y, z, 0.005, MD_MODEL);
    m.mGX[0] = m.mM[0] * 3.0; /* a sideways body force the fixed X ignores */
    CHECK(md_add_fix_id(&m, 'X', 1, &id) == MD_OK, "fix X");
    m.dT = 1e-4;
    md_step(&m, 1000);
    t = m.time;
    CHECK(m.aX[0] == 0 && m.mVX[0] == 0, "x stays 0 (%g), vx 0", (double)m.aX[0]);
    /* velocity Verlet is exact for constant acceleration, to rounding */
    CHECK_REL(m.aZ[0], -0.5 * g * t * t, 1e-9, "free fall along z");
    md_move_elements(&m, 1, &id, &dx, &dy, &dz);
    CHECK(m.aX[0] == dx, "explicit move moves the fixed direction");
    md_remove_fix_id(&m, 'X', 1, &id);
    md_step(&m, 1000);
    CHECK_REL(m.aX[0] - dx, 0.5 * 3.0 * (m.time - t) * (m.time - t), 1e-9, "freed X accelerates from rest");
    CHECK(md_add_fix_id(&m, 'Q', 1, &id) == MD_ERR_ARG, "direction Q refused");
    md_model_free(&m);
}

/* positions and velocities of the actives after steps, in original order */
static void tc_state(const md_model *m, const int *ids, int n, double *out)
{
    int e;
    for (e = 0; e < n; e++) {
        out[4 * e] = m->aX[ids[e]]; out[4 * e + 1] = m->aY[ids[e]]; out[4 * e + 2] = m->aZ[ids[e]];
        out[4 * e + 3] = ids[e] < m->mNum ? m->mVZ[ids[e]] : 0;
    }
}

/* Renumbering (docs/model.md 1): an active element with all DOF fixed acts as a
   wall; turning it into a wall (ids of all later actives shift down, rows,
   bonds and shear history follow) and back changes nothing physical. Only
   the order of summation differs, so positions agree to 1e-12 relative. */
static void test_renumber_physics(void)
{
    md_model a, b;
    int fixed, old2new[256], ids[256] = {0}, e, n, nm;
    double sa[1024], sb[1024], worst = 0;
    TEST("physics unchanged after active <-> wall renumbering");
    tc_heap(&a, 4, 0.003);
    tc_heap(&b, 4, 0.003);
    n = a.aNum - 1;
    nm = a.mNum;
    md_set_standard_dt(&a); md_set_standard_dt(&b);
    md_step(&a, 30000); md_step(&b, 30000); /* landed: contacts, shear history */
    /* a keeps a top-layer element as a fixed active; b makes it a wall (it
       touches no wall, so no bond becomes a wall-wall pair) */
    fixed = nm - 6;
    md_add_fix_id(&a, 'X', 1, &fixed); md_add_fix_id(&a, 'Y', 1, &fixed); md_add_fix_id(&a, 'Z', 1, &fixed);
    /* bond the pairs within 0.05 R: the heap still rocks, so the contacts
       of the moment (gap <= 0) are too few to count on */
    md_connect_all(&a, 0.05 * 0.005); md_connect_all(&b, 0.05 * 0.005);
    CHECK(md_bond_count(&a) > 60, "a landed heap has bonds: %lld", (long long)md_bond_count(&a));
    CHECK(md_define_wall_element(&b, 1, &fixed, old2new) == MD_OK, "define wall: %s", b.error);
    CHECK(b.mNum == nm - 1 && old2new[fixed] == nm - 1 && old2new[fixed + 1] == fixed && old2new[nm] == nm,
          "ids: %d -> %d, %d -> %d, first wall %d -> %d", fixed, old2new[fixed], fixed + 1, old2new[fixed + 1],
          nm, old2new[nm]);
    CHECK(md_bond_count(&a) == md_bond_count(&b), "bonds kept: %lld vs %lld", (long long)md_bond_count(&a),
          (long long)md_bond_count(&b));
    md_step(&a, 2000); md_step(&b, 2000);
    for (e = 0; e < n; e++) ids[e] = e;
    tc_state(&a, ids, n, sa);
    for (e = 0; e < n; e++) ids[e] = old2new[e];
    tc_state(&b, ids, n, sb);
    for (e = 0; e < 4 * n; e++)
        if (e % 4 != 3 && fabs(sa[e] - sb[e]) > worst) worst = fabs(sa[e] - sb[e]);
    CHECK(worst <= 1e-12 * 0.05, "positions differ by %g m", worst);
    /* and back to an active element, fixed again */
    e = nm - 1;
    CHECK(md_define_model_element(&b, 1, &e, old2new) == MD_OK, "define model: %s", b.error);
    e = old2new[nm - 1];
    md_add_fix_id(&b, 'X', 1, &e); md_add_fix_id(&b, 'Y', 1, &e); md_add_fix_id(&b, 'Z', 1, &e);
    CHECK(md_bond_count(&a) == md_bond_count(&b), "bonds kept going back");
    md_model_free(&a); md_model_free(&b);
}

/* Every refused input: MD_ERR_*, a message naming the problem, model unchanged. */
static void test_refusals(void)
{
    md_model m;
    md_material mat;
    double x[2] = {0, 0.01}, y[2] = {0, 0}, z[2] = {0, 0};
    md_real X[1] = {0}, Y[1] = {0.1}, Z[1] = {0}, Rbad[1] = {-1}, Rok[1] = {0.005}, nanv[1];
    md_obj o;
    int bad[1] = {99}, wall[1] = {2}, one[1] = {0};
    unsigned long long d;
    TEST("refused inputs leave the model unchanged");
    CHECK(md_material_init(&mat, "soft", 1e9, 0.3, 1e6, 1e7, 0.6, 2600, 0.01) == MD_ERR_MATERIAL, "nu 0.3 refused");
    CHECK(md_material_init(&mat, "slick", 1e9, 0.2, 1e6, 1e7, 0.2, 2600, 0.01) == MD_ERR_MATERIAL, "mui 0.2 refused");
    CHECK(md_material_init(&mat, "void", 0, 0.2, 1e6, 1e7, 0.6, 2600, 0.01) == MD_ERR_MATERIAL, "E 0 refused");
    CHECK(md_material_init(&mat, "dust", 1e9, 0.2, 1e6, 1e7, 0.6, 2600, -1) == MD_ERR_MATERIAL, "d < 0 refused");
    tc_model(&m, 9.8, 0, 3);
    tc_add(&m, 2, x, y, z, 0.005, MD_MODEL);
    tc_add(&m, 1, x, y, z, 0.005, MD_WALL);
    md_set_nearby_ball(&m);
    d = tc_digest(&m);
    mat = tc_rock();
    mat.nu = 0.3;
    CHECK(md_add_material(&m, &mat, NULL) == MD_ERR_MATERIAL && strstr(m.error, "Ks"), "add nu 0.3: %s", m.error);
    o.n = 1; o.x = X; o.y = Z; o.z = Z; o.r = Rbad; o.groupId = NULL;
    CHECK(md_add_elements(&m, &o, 0, MD_MODEL, NULL) == MD_ERR_ARG && strstr(m.error, "radius"), "radius -1: %s", m.error);
    nanv[0] = (md_real)NAN;
    o.r = Rok; o.x = nanv;
    CHECK(md_add_elements(&m, &o, 0, MD_WALL, NULL) == MD_ERR_ARG, "NaN x: %s", m.error);
    o.x = X;
    CHECK(md_add_elements(&m, &o, 5, MD_MODEL, NULL) == MD_ERR_ARG && strstr(m.error, "material"), "material 5: %s", m.error);
    CHECK(md_add_elements(&m, &o, 0, (md_kind)7, NULL) == MD_ERR_ARG, "kind 7");
    CHECK(md_define_wall_element(&m, 1, bad, NULL) == MD_ERR_ARG && strstr(m.error, "99"), "id 99: %s", m.error);
    CHECK(md_add_fix_id(&m, 'Z', 1, wall) == MD_ERR_ARG && strstr(m.error, "wall"), "fix a wall: %s", m.error);
    CHECK(md_move_elements(&m, 1, one, nanv, nanv, nanv) == MD_ERR_ARG, "NaN move");
    CHECK(md_connect(&m, 1, bad, 0, NULL, 0) == MD_ERR_ARG, "connect id 99");
    CHECK(md_set_damping(&m, -1) == MD_ERR_ARG, "negative damping");
    m.dT = 0;
    CHECK(md_step(&m, 10) == MD_ERR_STATE && strstr(m.error, "dT"), "step with dT 0: %s", m.error);
    CHECK(md_step(&m, -1) == MD_ERR_ARG, "negative steps");
    CHECK(tc_digest(&m) == d, "model unchanged by the refusals");
    md_model_free(&m);
    /* 2D: y must be 0, Y stays fixed */
    tc_model(&m, 9.8, 0, 2);
    o.x = X; o.y = Y; o.z = Z; o.r = Rok;
    CHECK(md_add_elements(&m, &o, 0, MD_MODEL, NULL) == MD_ERR_ARG && strstr(m.error, "2D"), "2D y = 0.1: %s", m.error);
    o.y = Z;
    CHECK(md_add_elements(&m, &o, 0, MD_MODEL, NULL) == MD_OK, "2D y = 0");
    CHECK(md_remove_fix_id(&m, 'Y', 1, one) == MD_ERR_STATE, "2D keeps Y fixed");
    m.mVY[0] = 1;
    md_set_standard_dt(&m);
    md_step(&m, 10);
    CHECK(m.aY[0] == 0, "2D element stays at y = 0");
    md_model_free(&m);
}

/* A plane wall (md_add_plane) holds a ball as a wall element of the
   ball's own radius and material would, however large the plane: at rest
   under gravity the ball sinks m g / Kn with Kn = kn / 2 (equal springs in
   series; statics), and the plane carries -m g (md_plane_force). Checked
   after damped settling: 1e-6 of the sink (the damping force left, v ~ 0).
   Refusals leave the model as it was; a renumbering carries each active's
   plane springs with it. */
static void test_plane_rest(void)
{
    md_model m;
    const double o[3] = {0, 0, 0}, up[3] = {0, 0, 2}, tilt[3] = {0, 0.5, 1}, bad[3] = {0, 0, 0};
    const double nanp[3] = {NAN, 0, 0};
    double x[2] = {0, 0.05}, y[2] = {0, 0}, z[2] = {0.005, 0.005}, f[3], sink, fs0[3];
    unsigned long long before;
    int id = -1, k;
    TEST("plane wall: a ball rests m g / (kn/2) deep, the plane carries m g; refusals; renumbering");
    tc_model(&m, 9.8, 0.5, 3);
    tc_add(&m, 2, x, y, z, 0.005, MD_MODEL);
    CHECK(md_add_plane(&m, o, up, 0, &id) == MD_OK && id == 0 && m.planes[0].normal[2] == 1, "a floor: %s", m.error);
    before = tc_digest(&m);
    CHECK(md_add_plane(&m, o, bad, 0, NULL) == MD_ERR_ARG && md_add_plane(&m, nanp, up, 0, NULL) == MD_ERR_ARG &&
          md_add_plane(&m, o, up, 3, NULL) == MD_ERR_ARG && m.nPlane == 1 && tc_digest(&m) == before,
          "a zero normal, a NaN point, a missing material refused, nothing changed: %s", m.error);
    md_set_standard_dt(&m);
    md_step(&m, 20000);
    sink = m.mM[0] * 9.8 / (0.5 * m.aKN[0]);
    CHECK_REL(0.005 - m.aZ[0], sink, 1e-6, "sink m g / Kn");
    CHECK(md_plane_force(&m, 0, f) == MD_OK, "plane force");
    CHECK_REL(-f[2], 2 * m.mM[0] * 9.8, 1e-6, "the plane carries both balls' weight");
    /* a tilted plane puts a shear spring on a ball; a renumbering keeps it
       with the ball (the other ball becomes a wall, ball 1 becomes 0) */
    md_model_free(&m);
    tc_model(&m, 9.8, 0.5, 3);
    x[1] = 0.3;
    tc_add(&m, 2, x, y, z, 0.005, MD_MODEL);
    md_add_plane(&m, o, tilt, 0, NULL);
    m.aZ[1] = m.aZ[0] = (md_real)(0.005 / cos(atan(0.5)) + 0.3 * 0); /* on the plane z = -y / 2 at y = 0 */
    md_set_standard_dt(&m);
    md_step(&m, 2000);
    for (k = 0; k < 3; k++) fs0[k] = m.pFs[3 + k];
    CHECK(fabs(fs0[1]) > 0, "ball 1 holds a shear spring on the tilted plane (%g N)", fs0[1]);
    CHECK(md_define_wall_element(&m, 1, (const int[]){0}, NULL) == MD_OK && m.mNum == 1, "%s", m.error);
    CHECK(m.pFs[0] == (md_real)fs0[0] && m.pFs[1] == (md_real)fs0[1] && m.pFs[2] == (md_real)fs0[2],
          "the spring moved with the ball to row 0");
    md_model_free(&m);
}

static void run_elements_tests(void)
{
    printf("4-5. the model and its elements\n");
    test_two_balls();
    test_fixed_dof();
    test_renumber_physics();
    test_refusals();
    test_plane_rest();
}
