/* Section 13 of matdem.h, groups and group operations (MatDEM d.GROUP,
   docs/model.md 9): the group table, connect and break by group, force
   cuts, moves and rotations, deletion with renumbering, minusGroup,
   group2Obj, group materials. Independent answers: the bond table of a row
   of six written out by hand, rotations and old -> new maps worked out by
   hand, a reference model without the force cut. One thread each
   (tc_on_one_thread). */

/* is the pair (i, j) bonded in row i (and, for two actives, in row j)? */
static int tg_bonded(const md_model *m, int i, int j)
{
    int s = md_find_slot(m, i, j), t = j < m->mNum ? md_find_slot(m, j, i) : s;
    if (!m->bFilter || s < 0 || t < 0) return 0;
    return m->bFilter[(size_t)i * m->nCol + s] && (j >= m->mNum || m->bFilter[(size_t)j * m->nCol + t]);
}

/* the expected bond pattern of the row, as a 12 x 12 table check */
static int tg_bonds_are(const md_model *m, const int (*pairs)[2], int n)
{
    int i, j, k;
    for (i = 0; i < m->mNum; i++)
        for (j = 0; j < m->aNum - 1; j++) {
            int want = 0;
            if (i == j) continue;
            for (k = 0; k < n; k++)
                if ((pairs[k][0] == i && pairs[k][1] == j) || (pairs[k][0] == j && pairs[k][1] == i)) want = 1;
            if (tg_bonded(m, i, j) != want) return 0;
        }
    return 1;
}

static void test_group_table(void)
{
    md_model m;
    const md_group *g;
    int ids[4] = {3, 1, 3, 0}, bad[1] = {99};
    TEST("groups: add (sorted, unique), reserved names, protect, delGroup");
    tg_row(&m);
    CHECK(md_add_group(&m, "C", 4, ids) == MD_OK, "add C: %s", m.error);
    g = md_get_group(&m, "C");
    CHECK(g && g->n == 3 && g->ids[0] == 0 && g->ids[1] == 1 && g->ids[2] == 3, "C = {0, 1, 3}");
    CHECK(md_add_group(&m, "groupX", 1, ids) == MD_ERR_ARG, "names starting with 'group' refused");
    CHECK(md_add_group(&m, "D", 1, bad) == MD_ERR_ARG && !md_get_group(&m, "D"), "a bad id is refused");
    CHECK(md_protect_group(&m, "C", 1) == MD_OK, "protect");
    CHECK(md_del_group(&m, "C") == MD_ERR_STATE && md_get_group(&m, "C"), "a protected group stays");
    CHECK(md_add_group(&m, "C", 1, ids) == MD_ERR_STATE && md_get_group(&m, "C")->n == 3,
          "a protected group is not redefined");
    md_protect_group(&m, "C", 0);
    CHECK(md_del_group(&m, "C") == MD_OK && !md_get_group(&m, "C") && m.aNum == 13,
          "delGroup forgets the group, keeps the elements");
    CHECK(md_set_group_id(&m, "B", 7) == MD_OK && m.groupId[3] == 7 && m.groupId[5] == 7 && m.groupId[2] == 0,
          "setGroupId writes groupId of the members only");
    md_model_free(&m);
}

static void test_group_bonds(void)
{
    md_model m;
    static const int inA[2][2] = {{0, 1}, {1, 2}};
    static const int inAB[3][2] = {{0, 1}, {1, 2}, {2, 3}};
    static const int only23[1][2] = {{2, 3}};
    static const int outer[4][2] = {{2, 3}, {0, 6}, {1, 7}, {2, 8}};
    int s;
    TEST("groups: connect/break inside, between and outward: exactly the pairs asked");
    tg_row(&m);
    /* touching pairs: i-(i+1) along the row, and each ball on its own wall i+6 */
    md_connect_group(&m, "A", NULL, 1e-9);
    CHECK(tg_bonds_are(&m, inA, 2), "connectGroup(A): 0-1, 1-2 only");
    md_connect_group(&m, "A", "B", 1e-9);
    CHECK(tg_bonds_are(&m, inAB, 3), "connectGroup(A, B): adds 2-3 only");
    md_break_group(&m, "A", NULL);
    CHECK(tg_bonds_are(&m, only23, 1), "breakGroup(A): 2-3 stays");
    md_connect_group_outer(&m, "A", 1e-9);
    CHECK(tg_bonds_are(&m, outer, 4), "connectGroupOuter(A): A to B and to its walls");
    md_break_group_outer(&m, "W");
    CHECK(tg_bonds_are(&m, only23, 1), "breakGroupOuter(W): the wall bonds go");
    md_connect_group(&m, "B", NULL, 1e-9);
    md_set_group_outer_bond_rate(&m, "A", 0.25);
    s = md_find_slot(&m, 2, 3);
    CHECK(s >= 0 && m.nBondRate[2 * m.nCol + s] == 0.25 && m.nBondRate[3 * m.nCol + md_find_slot(&m, 3, 2)] == 0.25,
          "setGroupOuterBondRate(A): 2-3 rate 0.25 in both rows");
    CHECK(m.nBondRate[3 * m.nCol + md_find_slot(&m, 3, 4)] == 1, "inner B link keeps rate 1");
    md_model_free(&m);
}

static void test_group_force_cut(void)
{
    md_model m, ref;
    md_real d = -0.0005, zero = 0;
    int three = 3, k;
    TEST("removeGroupForce: no force between the two groups, ever (also after renumbering)");
    tg_row(&m);
    tg_row(&ref);
    md_connect_group(&m, "A", "B", 1e-9);
    CHECK(md_remove_group_force(&m, "A", "B") == MD_OK, "cut: %s", m.error);
    CHECK(md_find_slot(&m, 2, 3) < 0 && md_find_slot(&m, 3, 2) < 0, "the pair 2-3 left both rows");
    CHECK(md_find_slot(&m, 3, 4) >= 0 && md_find_slot(&m, 2, 1) >= 0, "other pairs stay");
    /* push 3 into 2 by half a millimetre: the reference pushes back, the cut does not */
    md_move_elements(&m, 1, &three, &d, &zero, &zero);
    md_move_elements(&ref, 1, &three, &d, &zero, &zero);
    md_step(&m, 1); md_step(&ref, 1);
    CHECK(m.mVX[2] == 0 && m.mVX[3] == 0, "cut: 2 and 3 feel nothing (vx %g %g)", (double)m.mVX[2], (double)m.mVX[3]);
    CHECK(ref.mVX[2] < 0 && ref.mVX[3] > 0, "reference: 2 and 3 repel");
    /* turn 0 into a wall: ids shift, the cut follows */
    k = 0;
    md_define_wall_element(&m, 1, &k, NULL);
    md_set_nearby_ball(&m);
    CHECK(m.nForceCut == 1 && md_find_slot(&m, 1, 2) < 0 && md_find_slot(&m, 1, 0) >= 0,
          "after renumbering (old 2 -> 1, old 3 -> 2) the cut pair is still out");
    md_model_free(&m); md_model_free(&ref);
}

static void test_group_moves(void)
{
    md_model m;
    double c[3] = {0.01, 0, 0.01}, R = 0.005;
    int fix[1] = {1};
    TEST("moveGroup / rotateGroup: forced, walls and fixed DOF included");
    tg_row(&m);
    md_add_fix_id(&m, 'X', 1, fix);
    md_move_group(&m, "A", 0.001, 0.002, -0.003);
    CHECK(m.aX[1] == 2 * R + 0.001 && m.aY[1] == 0.002 && m.aZ[1] == 2 * R - 0.003, "a fixed active moves");
    md_move_group(&m, "W", 0, 0, -0.001);
    CHECK(m.aZ[6] == -0.001 && m.aZ[11] == -0.001, "walls move");
    /* 90 degrees in XZ about (0.01, 0, 0.01): B's (x, z) -> (cx - (z - cz), cz + (x - cx)) */
    md_rotate_group(&m, "B", "XZ", 90, c);
    CHECK(fabs(m.aX[3] - 0.01) < 1e-15 && fabs(m.aZ[3] - 0.03) < 1e-15, "3: (0.03, 0.01) -> (0.01, 0.03)");
    CHECK(fabs(m.aX[5] - 0.01) < 1e-15 && fabs(m.aZ[5] - 0.05) < 1e-15, "5: (0.05, 0.01) -> (0.01, 0.05)");
    CHECK(md_rotate_group(&m, "B", "XX", 10, NULL) == MD_ERR_ARG, "a bad plane is refused");
    md_model_free(&m);
}

static void test_group_delete(void)
{
    md_model m;
    int o2n[13], k, same = 1, del[2] = {4, 7};
    md_real x0[13];
    const char *two[2] = {"A", "B"};
    TEST("delElement: protected refused (model unchanged), renumbering, groups and bonds follow");
    tg_row(&m);
    md_connect_all(&m, 1e-9);
    md_protect_group(&m, "W", 1);
    for (k = 0; k < m.aNum; k++) x0[k] = m.aX[k];
    CHECK(md_del_element(&m, 2, del, o2n) == MD_ERR_STATE, "7 is a protected wall: refused");
    for (k = 0; k < m.aNum; k++) same &= x0[k] == m.aX[k];
    CHECK(same && m.aNum == 13 && m.mNum == 6 && md_get_group(&m, "A")->n == 3 && md_bond_count(&m) == 11,
          "model unchanged");
    md_protect_group(&m, "W", 0);
    CHECK(md_del_element(&m, 2, del, o2n) == MD_OK, "delete 4 and wall 7: %s", m.error);
    CHECK(o2n[0] == 0 && o2n[3] == 3 && o2n[4] == -1 && o2n[5] == 4 && o2n[6] == 5 && o2n[7] == -1 &&
          o2n[8] == 6 && o2n[11] == 9 && o2n[12] == 10, "old -> new map");
    CHECK(m.mNum == 5 && m.aNum == 11, "counts %d %d", m.mNum, m.aNum);
    CHECK(md_get_group(&m, "B")->n == 2 && md_get_group(&m, "B")->ids[1] == 4 && md_get_group(&m, "W")->n == 5,
          "groups renumbered, deleted ids dropped");
    CHECK(tg_bonded(&m, 2, 3) && !tg_bonded(&m, 3, 4) && tg_bonded(&m, 4, 9) && tg_bonded(&m, 0, 5),
          "bonds follow the new ids (old 5-11 is 4-9)");
    CHECK(md_del_group_elements(&m, 2, two, NULL) == MD_OK && m.mNum == 0 && m.aNum == 6,
          "two groups in one call: %s", m.error);
    md_model_free(&m);
}

static void test_group_minus_obj_mat(void)
{
    md_model m, m2;
    md_obj o;
    md_material hard;
    int big[1] = {2}, k, mat;
    TEST("minusGroup, group2Obj, setGroupMat / groupMat2Model");
    tg_row(&m);
    md_add_group(&m, "big", 1, big);
    /* element 2 with radius x 2.2 reaches 1 and 3 (centre distance 2R < R + 2.2R) but
       not 0 and 4 (4R > 3.2R); the walls are not in A */
    CHECK(md_minus_group(&m, "A", "big", 2.2, NULL) == MD_OK, "minus: %s", m.error);
    CHECK(m.mNum == 5 && md_get_group(&m, "A")->n == 2 && md_get_group(&m, "A")->ids[1] == 1,
          "only A's 1 overlaps: A = {0, 1(old 2)}");
    CHECK(md_group2obj(&m, "B", &o) == MD_OK && o.n == 3, "group2Obj");
    md_obj_free(&o);
    CHECK(o.n == 0 && o.x == NULL, "md_obj_free empties the object");
    /* one release call for every md_obj the library makes (the sanitizer
       run would catch a wrong free) */
    {
        const double plate[3] = {0.05, 0.05, 0};
        CHECK(md_dense_model(0.8, 0.005, MD_SHAPE_BOX, plate, &o) == MD_OK && o.n > 0, "denseModel plate");
        md_obj_free(&o);
        CHECK(o.n == 0 && o.x == NULL && o.groupId == NULL, "md_obj_free releases a denseModel object");
        CHECK(md_group2obj(&m, "B", &o) == MD_OK, "group2Obj");
        md_dense_free(&o);
        CHECK(o.n == 0 && o.x == NULL, "md_dense_free releases a group2Obj object");
    }
    md_set_group_id(&m, "B", 10);
    md_group2obj(&m, "B", &o);
    tc_model(&m2, 0, 0, 3);
    CHECK(md_add_elements(&m2, &o, 0, MD_MODEL, NULL) == MD_OK && m2.mNum == 3, "added to another model");
    for (k = 0; k < 3; k++)
        CHECK(m2.aX[k] == m.aX[md_get_group(&m, "B")->ids[k]] && m2.groupId[k] == 10, "element %d copied", k);
    md_obj_free(&o);
    md_model_free(&m2);
    md_material_init(&hard, "hard", 1e10, 0.2, 1e6, 1e7, 0.6, 2600, 0.01);
    md_add_material(&m, &hard, &mat);
    CHECK(md_set_group_mat(&m, "B", 9) == MD_ERR_ARG, "unknown material refused");
    md_set_group_mat(&m, "B", mat);
    md_group_mat2model(&m);
    k = md_get_group(&m, "B")->ids[0];
    CHECK(m.aKN[k] == (md_real)m.Mats[mat].kn && m.aMatId[k] == mat && m.aMatId[0] == 0,
          "B gets the hard stiffness, A keeps its own");
    CHECK_REL(m.mM[k], m.Mats[mat].mass, 1e-15, "mass from the material");
    md_model_free(&m);
}

static void run_groups_tests(void)
{
    printf("13. groups\n");
    tc_on_one_thread(test_group_table);
    tc_on_one_thread(test_group_bonds);
    tc_on_one_thread(test_group_force_cut);
    tc_on_one_thread(test_group_moves);
    tc_on_one_thread(test_group_delete);
    tc_on_one_thread(test_group_minus_obj_mat);
}
