/* Section 3 of matdem.h, materials: macro <-> micro parameters. Independent
   answers: the formulas of docs/model.md 5 worked by hand for one material
   and the inverse map giving back the rated inputs; for elastic materials
   the textbook Hertz modulus E / (1 - nu^2), the masses rho pi d^3 / 6 and
   rho d^3 / sqrt 2 and elasticity's limit nu <= 0.5; an FCC bonded block
   loaded along [111], and an affine strain of it, giving back E and nu
   (docs/model.md 13). */

/* docs/model.md 5 by hand for one material, and the inverse map giving back the
   rated inputs (the formulas are exact inverses, so to rounding). */
static void test_materials(void)
{
    md_material mat;
    md_micro p;
    double E = 3e10, nu = 0.2, Tu = 5e6, Cu = 5e7, mui = 0.8, rho = 2500, d = 0.02, macro[6], back[6];
    double s2 = sqrt(2.0), Er = E * 2.7, nr = nu * 0.8, Kn, Ks, I, mup;
    int k;
    TEST("materials: macro -> micro by hand, inverse map");
    CHECK(md_material_init(&mat, "granite", E, nu, Tu, Cu, mui, rho, d) == MD_OK, "granite");
    Kn = s2 * Er * d / (4 * (1 - 2 * nr));
    Ks = Kn * (1 - 5 * nr) / (1 + nr);
    I = pow(sqrt(1 + (mui * 1.0) * (mui * 1.0)) + mui, 2);
    mup = s2 * (I - 2) / (2 * (1 + I));
    CHECK_REL(mat.kn, 2 * Kn, 1e-14, "element kn = 2 Kn");
    CHECK_REL(mat.ks, 2 * Ks, 1e-14, "element ks = 2 Ks");
    CHECK_REL(mat.mup, mup, 1e-14, "mup");
    CHECK_REL(mat.fs0, (1 - s2 * mup) * Cu * 6.5 * d * d / 6, 1e-14, "Fs0");
    CHECK_REL(mat.mass, rho * 1.19 * d * d * d / s2, 1e-14, "mass");
    macro[0] = Er; macro[1] = nr; macro[2] = Tu * 6; macro[3] = Cu * 6.5; macro[4] = mui; macro[5] = rho * 1.19;
    md_macro_to_micro(macro, d, &p, NULL, 0);
    md_micro_to_macro(&p, d, back);
    for (k = 0; k < 6; k++) CHECK_REL(back[k], macro[k], 1e-12, "inverse map");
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

/* docs/model.md 13: a close-packed FCC bonded block, built with the
   stiffnesses of docs/model.md 5 (rates 1), loaded along [111], gives back
   E and nu. Layers are triangular lattices stacked ABC along Z; strains and
   stress are read in the interior so the free surfaces stay out. */
static void test_fcc_111(void)
{
    md_model m;
    md_model_desc d = md_default_model_desc();
    md_material mat;
    const int NX = 10, NY = 10, NZ = 14;
    double R = 0.005, D = 2 * R, hz = D * sqrt(2.0 / 3.0), sig = -2e5, macro[6];
    md_micro p;
    static md_real X[1400], Y[1400], Z[1400], Rr[1400], z0[1400], x0[1400];
    md_obj o;
    int i, j, k, n = 0, id, bot[100], nb = 0, one;
    double E, nu, ez, ex, syy, szz, cnt;
    TEST("FCC block along [111]: E and nu of docs/model.md 5 come back");
    md_material_init(&mat, "fcc", 1e8, 0.15, 1e9, 1e10, 0.6, 2600, D);
    for (k = 0; k < 6; k++) mat.rate[k] = 1; /* the formulas are exact for this lattice */
    md_material_compute(&mat);
    d.gravity = 0; d.damping_rate = 0.3; d.track_energy = 0;
    md_model_init(&m, &d);
    md_add_material(&m, &mat, &id);
    for (k = 0; k < NZ; k++)
        for (j = 0; j < NY; j++)
            for (i = 0; i < NX; i++) {
                X[n] = D * (i + 0.5 * (j % 2) + 0.5 * (k % 3));
                Y[n] = D * (sqrt(3.0) / 2 * j + sqrt(3.0) / 6 * (k % 3));
                Z[n] = hz * k;
                Rr[n] = R;
                n++;
            }
    o.n = n; o.x = X; o.y = Y; o.z = Z; o.r = Rr; o.groupId = NULL;
    md_add_elements(&m, &o, id, MD_MODEL, NULL);
    md_connect_all(&m, 1e-9 * D);
    CHECK(md_bond_count(&m) > 5 * n, "bonded lattice: %lld bonds", (long long)md_bond_count(&m));
    for (i = 0; i < NX * NY; i++) bot[nb++] = i;
    md_add_fix_id(&m, 'Z', nb, bot);
    one = 0;
    md_add_fix_id(&m, 'X', 1, &one); md_add_fix_id(&m, 'Y', 1, &one);
    one = NX - 1;
    md_add_fix_id(&m, 'Y', 1, &one); /* no rigid turn about Z */
    for (i = 0; i < n; i++) { x0[i] = m.aX[i]; z0[i] = m.aZ[i]; }
    /* the top layer carries the stress: area per element sqrt(3)/2 D^2 */
    for (i = n - NX * NY; i < n; i++) m.mGZ[i] = (md_real)(sig * sqrt(3.0) / 2 * D * D);
    md_set_standard_dt(&m);
    md_step(&m, 6000); /* converged: 30000 steps give the same three digits */
    /* interior: layers 4..NZ-5, columns 2..NX-3, rows 2..NY-3 */
    {
        double szz2 = 0, sxx = 0, sxe = 0, sze = 0; /* the means come below */
        cnt = 0;
        for (k = 4; k < NZ - 4; k++)
            for (j = 2; j < NY - 2; j++)
                for (i = 2; i < NX - 2; i++) {
                    int e = (k * NY + j) * NX + i;
                    double uz = m.aZ[e] - z0[e], ux = m.aX[e] - x0[e];
                    szz2 += z0[e] * z0[e]; sze += z0[e] * uz;
                    sxx += x0[e] * x0[e]; sxe += x0[e] * ux;
                    cnt++;
                }
        /* strain = slope of displacement over position (least squares) */
        {
            double mz = 0, mx = 0, muz = 0, mux = 0, c2 = 0;
            for (k = 4; k < NZ - 4; k++)
                for (j = 2; j < NY - 2; j++)
                    for (i = 2; i < NX - 2; i++) {
                        int e = (k * NY + j) * NX + i;
                        mz += z0[e]; mx += x0[e]; muz += m.aZ[e] - z0[e]; mux += m.aX[e] - x0[e]; c2++;
                    }
            mz /= c2; mx /= c2; muz /= c2; mux /= c2;
            ez = (sze / cnt - mz * muz) / (szz2 / cnt - mz * mz);
            ex = (sxe / cnt - mx * mux) / (sxx / cnt - mx * mx);
        }
    }
    /* interior stress: sum of f (x) branch over interior elements / their lattice volume D^3/sqrt 2 */
    {
        md_real *st = (md_real *)malloc((size_t)m.mNum * 6 * sizeof(md_real));
        double vs = 4.0 / 3.0 * MD__PI * R * R * R, vc = D * D * D / sqrt(2.0);
        md_element_stress(&m, st);
        syy = szz = 0;
        for (k = 4; k < NZ - 4; k++)
            for (j = 2; j < NY - 2; j++)
                for (i = 2; i < NX - 2; i++) {
                    int e = (k * NY + j) * NX + i;
                    szz += st[6 * e + 2] * vs / vc; syy += st[6 * e + 1] * vs / vc;
                }
        szz /= cnt; syy /= cnt;
        free(st);
    }
    p.Kn = 0.5 * mat.kn; p.Ks = 0.5 * mat.ks; p.Xb = 2 * mat.xb; p.Fs0 = mat.fs0; p.mup = mat.mup; p.Mp = mat.mass;
    md_micro_to_macro(&p, D, macro);
    E = szz / ez;
    nu = -ex / ez;
    printf("    FCC [111] %dx%dx%d: interior stress %.4g Pa (applied %.4g), lateral %.3g Pa\n", NX, NY, NZ, szz, sig, syy);
    printf("    E %.5g (target %.5g, ratio %.4f), nu %.4f (target %.4f)\n", E, macro[0], E / macro[0], nu, macro[1]);
    CHECK_REL(macro[0], 1e8, 1e-12, "inverse map gives E back");
    /* Measured on this 10 x 10 x 14 block: E/target 1.0013, nu 0.138. The free
       faces carry less stress (edge columns 0.76 of the mean), so the interior
       is not in pure uniaxial stress (lateral stress ~1 % of axial) and nu
       comes out low by ~0.012; E, from interior stress and strain, within 0.2 %.
       Tolerances: E 1 %, nu 0.015. The exact, boundary-free check follows. */
    CHECK_REL(E, macro[0], 0.01, "E along [111], finite block");
    CHECK(fabs(nu - macro[1]) < 0.015, "nu along [111], finite block: %g vs %g", nu, macro[1]);
    /* Affine check, exact: give every element the displacement of the uniaxial
       stress state of the target (eps_z, eps_x = eps_y = -nu eps_z) and read the
       interior stress: it must be (0, 0, E eps_z). A Bravais lattice deforms
       affinely, so the interior sees no boundary. Strain 1e-6: the geometric
       nonlinearity is ~1e-6 relative; tolerance 1e-4. */
    {
        md_real *dx = (md_real *)malloc(3 * (size_t)n * sizeof(md_real)), *st;
        int *all = (int *)malloc((size_t)n * sizeof(int));
        double epz = -1e-6, epx = -macro[1] * epz, vs = 4.0 / 3.0 * MD__PI * R * R * R, vc = D * D * D / sqrt(2.0);
        double sx = 0, sy = 0, sz = 0, c = 0;
        md_model_free(&m);
        md_model_init(&m, &d);
        md_add_material(&m, &mat, &id);
        md_add_elements(&m, &o, id, MD_MODEL, NULL);
        md_connect_all(&m, 1e-9 * D);
        for (i = 0; i < n; i++) {
            all[i] = i;
            dx[i] = (md_real)(epx * X[i]); dx[n + i] = (md_real)(epx * Y[i]); dx[2 * n + i] = (md_real)(epz * Z[i]);
        }
        for (k = 0; k < 3; k++) md_add_fix_id(&m, "XYZ"[k], n, all);
        md_set_standard_dt(&m);
        md_move_elements(&m, n, all, dx, dx + n, dx + 2 * n);
        md_step(&m, 1); /* forces from the move; nothing integrates (all DOF fixed) */
        st = (md_real *)malloc((size_t)n * 6 * sizeof(md_real));
        md_element_stress(&m, st);
        for (k = 2; k < NZ - 2; k++)
            for (j = 2; j < NY - 2; j++)
                for (i = 2; i < NX - 2; i++) {
                    int e = (k * NY + j) * NX + i;
                    sx += st[6 * e] * vs / vc; sy += st[6 * e + 1] * vs / vc; sz += st[6 * e + 2] * vs / vc; c++;
                }
        sx /= c; sy /= c; sz /= c;
        printf("    affine: E %.8g (target %.8g), lateral/axial stress %.2e %.2e\n", sz / epz, macro[0], sx / sz, sy / sz);
        CHECK_REL(sz / epz, macro[0], 1e-4, "affine [111]: E exact");
        CHECK(fabs(sx / sz) < 1e-4 && fabs(sy / sz) < 1e-4, "affine [111]: no lateral stress with nu of docs/model.md 5 (%g, %g)",
              sx / sz, sy / sz);
        free(dx); free(all); free(st);
    }
    md_model_free(&m);
}

static void run_materials_tests(void)
{
    printf("3. materials\n");
    test_materials();
    test_material_elastic();
    tc_on_one_thread(test_fcc_111);
}
