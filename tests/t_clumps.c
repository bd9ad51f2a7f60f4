/* Section 15 of matdem.h, clumps and dense structures (docs/model.md 8).
   Independent answers: a clump pair starts force free, pulls back with
   Kn (L - L0) and lets go on the step its gap passes dSide; createClump
   makes clumps of 2..8 elements with group ids from -11 down; a clump net
   with fixed edges holds a dropped block at rest one diameter above it. */

/* Two-element clump (docs/model.md 8): declared with overlap l0 = 0.5 R it is force
   free; pulled apart by explicit moves it pulls back with Kn (L - L0) even far
   past the breaking force of a bond, and lets go only when the gap passes the
   search range dSide. */
static void test_clump_pair(void)
{
    md_model m;
    double R = 0.005, x[2] = {0, 1.5 * R}, y[2] = {0, 0}, z[2] = {0, 0}, L0 = 1.5 * R, Kn, dx = 0.01 * R, ratio;
    int ids[2] = {0, 1}, s, k, broke_at = -1, ok = 1;
    TEST("clump pair: starts force free, elastic, breaks only past the search range");
    tc_model(&m, 0, 0, 3);
    tc_add(&m, 2, x, y, z, R, MD_MODEL);
    for (k = 0; k < 3; k++) md_add_fix_id(&m, "XYZ"[k], 2, ids);
    CHECK(md_check_overlaps(&m, 0.25, NULL, NULL, &ratio) == MD_ERR_STATE && fabs(ratio - 0.5) < 1e-12,
          "overlap 0.5 R detected (ratio %g)", ratio);
    CHECK(md_set_clump(&m, 2, ids) == MD_OK, "md_set_clump: %s", m.error);
    CHECK(md_check_overlaps(&m, 0.25, NULL, NULL, NULL) == MD_OK, "a clump pair is not a big overlap");
    md_set_standard_dt(&m);
    CHECK(md_step(&m, 1) == MD_OK, "step: %s", m.error);
    s = md_find_slot(&m, 0, 1);
    CHECK(s >= 0 && tcx_fn(&m, 0, s) == 0 && tcx_fn(&m, 1, md_find_slot(&m, 1, 0)) == 0, "force free at the start");
    Kn = 0.5 * m.aKN[0];
    m.aBF[0] = m.aBF[1] = (md_real)1e-9; /* a bond would break at once */
    for (k = 1; k <= 100 && broke_at < 0; k++) {
        int one = 1;
        md_real mx = (md_real)dx, zero = 0;
        double L;
        md_move_elements(&m, 1, &one, &mx, &zero, &zero);
        md_step(&m, 1);
        L = m.aX[1] - m.aX[0];
        s = md_find_slot(&m, 0, 1);
        if (s < 0 || !m.bFilter[s]) { broke_at = k; break; }
        if (fabs(tcx_fn(&m, 0, s) - Kn * (L - L0)) > 1e-9 * Kn * (L - L0)) ok = 0;
    }
    CHECK(ok, "tension Kn (L - L0) while stretched");
    /* gap = L - 2R passes dSide = 0.4 R at stretch 0.9 R: step 91 */
    CHECK(broke_at == 91, "let go at step %d, expected 91 (gap > dSide = %g)", broke_at, m.dSide);
    md_model_free(&m);
}

/* automatic clumps: groups of 2..8 touching elements, ids -11, -12, ... */
static void test_create_clump(void)
{
    md_model m;
    md_obj o;
    double p[3] = {0.04, 0.04, 0.04};
    int nc = 0, e, g, bad = 0, total = 0;
    TEST("createClump: irregular clumps of 2..8 elements, group ids from -11 down");
    tc_model(&m, 0, 0, 3);
    CHECK(md_dense_model(1.0, 0.005, MD_SHAPE_BOX, p, &o) == MD_OK && o.n == 125, "5^3 lattice (%d)", o.n);
    md_add_elements(&m, &o, 0, MD_MODEL, NULL);
    md_dense_free(&o);
    CHECK(md_create_clump(&m, 0, NULL, 0.5, 7, &nc) == MD_OK && nc > 10, "made %d clumps", nc);
    for (g = -11; g > -11 - nc; g--) {
        int cnt = 0;
        for (e = 0; e < m.mNum; e++) cnt += m.groupId[e] == g;
        if (cnt < 2 || cnt > 8) bad++;
        total += cnt;
    }
    CHECK(bad == 0 && total > m.mNum / 2, "%d clumps out of 2..8, %d of %d elements in clumps", bad, total, m.mNum);
    CHECK(md_create_clump(&m, 0, NULL, 2.0, 7, NULL) == MD_ERR_ARG, "distribRate 2 refused");
    CHECK(md_set_clump(&m, 0, NULL) == MD_OK, "setClump on the group ids");
    md_set_standard_dt(&m);
    CHECK(md_step(&m, 10) == MD_OK, "steps");
    md_model_free(&m);
}

/* A clump net (makeNet, Rrate 0.8) with fixed edges catches a clump block
   dropped on it at 1 m/s: the block comes to rest above the plane the edges
   hold, the net sags but keeps every clump link. */
static void test_clump_net(void)
{
    md_model m;
    md_model_desc d = md_default_model_desc();
    md_material mat = tc_rock();
    md_obj net, blk;
    double R = 0.004, W = 0.12, p[3] = {0.032, 0.032, 0.032}, zmin = 1, vmax = 0;
    int id, e, first, nNet, *ids;
    int64_t bonds0;
    TEST("clump net with fixed edges holds a dropped block");
    d.gravity = 9.8; d.damping_rate = 0.002;
    md_model_init(&m, &d);
    md_add_material(&m, &mat, &id);
    md_make_net(0.8, W, W, 0.02, 0.02, R, &net);
    md_add_elements(&m, &net, id, MD_MODEL, NULL);
    nNet = m.mNum;
    ids = (int *)calloc((size_t)nNet + 1, sizeof(int));
    for (e = 0; e < nNet; e++) ids[e] = e;
    md_set_clump(&m, nNet, ids);
    for (e = 0, first = 0; e < nNet; e++) /* the edges of the net */
        if (m.aX[e] < 1e-9 || m.aX[e] > W - 1e-9 || m.aY[e] < 1e-9 || m.aY[e] > W - 1e-9) ids[first++] = e;
    md_add_fix_id(&m, 'X', first, ids); md_add_fix_id(&m, 'Y', first, ids); md_add_fix_id(&m, 'Z', first, ids);
    md_dense_model(0.8, R, MD_SHAPE_BOX, p, &blk);
    md_obj_move(&blk, 0.5 * W - 0.016, 0.5 * W - 0.016, 2 * R + 0.002);
    md_add_elements(&m, &blk, id, MD_MODEL, &first);
    for (e = 0; e < blk.n; e++) m.groupId[first + e] = -11;
    md_set_clump(&m, 0, NULL);
    bonds0 = md_bond_count(&m);
    for (e = first; e < m.mNum; e++) m.mVZ[e] = -1;
    md_set_standard_dt(&m);
    CHECK(md_step(&m, 15000) == MD_OK, "step: %s", m.error);
    for (e = first; e < m.mNum; e++) {
        if (m.aZ[e] < zmin) zmin = m.aZ[e];
        if (fabs(m.mVZ[e]) > vmax) vmax = fabs(m.mVZ[e]);
    }
    printf("    net %d elements, block %d, dt %.3g s, %.4g s simulated, block bottom %.4g m, max |vz| %.3g m/s\n",
           nNet, blk.n, m.dT, m.time, zmin, vmax);
    /* resting on the net lines: bottom centres one diameter above the net's */
    CHECK(zmin > R && zmin < 2.02 * R, "block bottom at z = %.4g m (net plane z = 0, 2R = %g)", zmin, 2 * R);
    CHECK(vmax < 0.05, "block at rest: |vz| <= %.3g m/s", vmax);
    CHECK(md_bond_count(&m) == bonds0, "clump links kept: %lld of %lld", (long long)md_bond_count(&m), (long long)bonds0);
    free(ids);
    md_dense_free(&net); md_dense_free(&blk);
    md_model_free(&m);
}

static void run_clumps_tests(void)
{
    printf("15. clumps\n");
    test_clump_pair();
    test_create_clump();
    test_clump_net();
}
