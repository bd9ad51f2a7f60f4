/* Kernel tests (fast contact kernel and stepping). The fast kernel
   computes each pair once and mirrors it; the reference kernel computes every
   slot on its own. Both apply one law with the same operations in the same
   order, and every row sums its slots in slot order, so they must agree to
   the bit, with any thread count, and whether nBall is rebuilt every step or
   only when elements have moved far (a rebuild changes where a pair sits in
   its row, not what is added, since non-contacting slots add exact zeros). */

/* The scene: a bonded column of 3 x 3 x 7 elements on simple-cubic sites
   (exactly touching) between a bonded floor and a bonded lid of wall
   elements. The lid is pulled sideways and up by explicit moves, so bonds
   carry tension and shear and break in shear; three loose
   balls fall onto the lid with sideways speed and slide on it (friction
   heat). Gravity and a little damping are on. */
static int tk_scene(md_model *m)
{
    const double R = 0.005, d = 2 * R;
    md_real X[128], Y[128], Z[128], Rr[128];
    md_obj o;
    int n = 0, i, j, k, mat;
    md_material rock = tc_rock();
    md_model_desc desc = md_default_model_desc();
    desc.gravity = 9.8;
    desc.damping_rate = 0.002;
    if (md_model_init(m, &desc) != MD_OK || md_add_material(m, &rock, &mat) != MD_OK) return 1;
    /* floor (z = 0) and lid (z = 8 d), walls */
    for (k = 0; k < 2; k++)
        for (i = 0; i < 3; i++)
            for (j = 0; j < 3; j++) {
                X[n] = i * d; Y[n] = j * d; Z[n] = k * 8 * d; Rr[n] = R; n++;
            }
    o.n = n; o.x = X; o.y = Y; o.z = Z; o.r = Rr; o.groupId = NULL;
    if (md_add_elements(m, &o, mat, MD_WALL, NULL) != MD_OK) return 1;
    /* the column, actives */
    n = 0;
    for (k = 1; k <= 7; k++)
        for (i = 0; i < 3; i++)
            for (j = 0; j < 3; j++) {
                X[n] = i * d; Y[n] = j * d; Z[n] = k * d; Rr[n] = R; n++;
            }
    o.n = n;
    if (md_add_elements(m, &o, mat, MD_MODEL, NULL) != MD_OK) return 1;
    if (md_connect_all(m, 1e-9) != MD_OK) return 1;
    /* a weak shear strength, so bonds also fail in shear (MatDEM's aFS0 is
       writable per element) */
    for (i = 0; i < m->aNum - 1; i++) m->aFS0[i] *= 0.1;
    /* loose balls above the lid, not bonded */
    n = 0;
    for (i = 0; i < 3; i++) { X[n] = i * d + 0.3 * R; Y[n] = d; Z[n] = 9 * d + 1e-5; Rr[n] = R; n++; }
    o.n = n;
    if (md_add_elements(m, &o, mat, MD_MODEL, NULL) != MD_OK) return 1;
    if (md_set_standard_dt(m) != MD_OK) return 1;
    for (i = m->mNum - 3; i < m->mNum; i++) { m->mVX[i] = 0.05; m->mVZ[i] = -0.05; }
    return md_energy_reset(m) != MD_OK;
}

/* run the scene, one md_step call per step: every step the lid moves by
   (3e-7, 0, 1e-7) m, a few 1e-5 of d, shearing and lifting its bonds until
   they fail in shear (tensile cracks: test_bar_breaks) */
static int tk_run_chunks(md_model *m, int n_steps, int chunk)
{
    int walls[18], e, s;
    md_real dx[18], dy[18], dz[18];
    for (e = 0; e < 18; e++) { /* walls: floor first (they stay), then lid */
        dx[e] = e < 9 ? 0 : 3e-7 * chunk; dy[e] = 0; dz[e] = e < 9 ? 0 : 1e-7 * chunk;
    }
    for (s = 0; s < n_steps; s += chunk) {
        for (e = 0; e < 18; e++) walls[e] = m->mNum + e;
        if (md_move_elements(m, 18, walls, dx, dy, dz) != MD_OK) return 1;
        if (md_step(m, chunk) != MD_OK) return 1;
    }
    return 0;
}

static int tk_run(md_model *m, int n_steps) { return tk_run_chunks(m, n_steps, 1); }

/* same bits in every state array the stepping writes */
static int tk_same(const md_model *a, const md_model *b)
{
    size_t na = (size_t)a->aNum * sizeof(md_real), nm = (size_t)a->mNum * sizeof(md_real);
    int h;
    if (a->aNum != b->aNum || a->mNum != b->mNum || a->nCrack != b->nCrack) return 0;
    if (memcmp(a->aX, b->aX, na) || memcmp(a->aY, b->aY, na) || memcmp(a->aZ, b->aZ, na)) return 0;
    if (memcmp(a->mVX, b->mVX, nm) || memcmp(a->mVY, b->mVY, nm) || memcmp(a->mVZ, b->mVZ, nm)) return 0;
    for (h = 0; h < MD_HEAT_COUNT; h++)
        if (memcmp(a->mHeat[h], b->mHeat[h], nm)) return 0;
    return !memcmp(a->mWork, b->mWork, nm);
}

static int tk_count_cracks(const md_model *m, int type)
{
    int64_t c;
    int n = 0;
    for (c = 0; c < m->nCrack; c++) n += m->cracks[c].type == type;
    return n;
}

/* slots (i, s) and their mirrors (j, t) hold exact opposites */
static int tk_mirrors_exact(const md_model *m)
{
    int i, s;
    for (i = 0; i < m->mNum; i++)
        for (s = 0; s < m->nCol; s++) {
            size_t a = (size_t)i * m->nCol + s, b;
            int j = m->nBall[a], t;
            if (j >= m->mNum) continue;
            t = md_find_slot(m, j, i);
            if (t < 0) return 0;
            b = (size_t)j * m->nCol + t;
            if (m->nFnX[a] != -m->nFnX[b] || m->nFnY[a] != -m->nFnY[b] || m->nFnZ[a] != -m->nFnZ[b]) return 0;
            if (m->nFsX && (m->nFsX[a] != -m->nFsX[b] || m->nFsY[a] != -m->nFsY[b] || m->nFsZ[a] != -m->nFsZ[b]))
                return 0;
            if ((m->bFilter && m->bFilter[a] != m->bFilter[b]) || m->cFilter[a] != m->cFilter[b]) return 0;
        }
    return 1;
}

enum { TK_STEPS = 1200 };

static void test_fast_vs_reference(void)
{
    md_model f, r;
    md_energies ef, er;
    TEST("fast kernel = reference kernel, bit for bit (bonds, cracks, sliding, moved walls)");
    CHECK(tk_scene(&f) == 0 && tk_scene(&r) == 0, "build the scene: %s", f.error);
    r.reference_kernel = 1;
    CHECK(tk_run(&f, TK_STEPS) == 0 && tk_run(&r, TK_STEPS) == 0, "run: %s / %s", f.error, r.error);
    md_energy(&f, &ef);
    md_energy(&r, &er);
    /* the scene must exercise what it claims to */
    CHECK(tk_count_cracks(&f, MD_CRACK_SHEAR) > 0, "no shear crack (%lld cracks)", (long long)f.nCrack);
    CHECK(ef.heat[MD_HEAT_FRICTION] > 0, "no friction heat: nothing slid");
    CHECK(ef.work != 0, "no work from the moved lid");
    CHECK(tk_same(&f, &r), "positions, velocities, heats or work differ between fast and reference");
    CHECK(f.nCrack == r.nCrack, "crack logs differ: %lld vs %lld", (long long)f.nCrack, (long long)r.nCrack);
    CHECK(ef.heat_total == er.heat_total && ef.elastic == er.elastic, "energy totals differ");
    CHECK(tk_mirrors_exact(&f) && tk_mirrors_exact(&r), "a slot and its mirror are not exact opposites");
    /* the budget closes: mechanical + heat - work stays at its start. Velocity
       Verlet conserves energy to O(dt^2) per period and the trapezoid heats
       and work carry the same order of error (1e-5 here, cracks included);
       1e-3 leaves room for that, while a crack's energy left out would show
       as 1e-2 or more */
    CHECK(ef.budget_relative < 1e-3, "energy budget %.3g of scale %.3g J (rel %.3g)", ef.budget, ef.scale,
          ef.budget_relative);
    md_model_free(&f);
    md_model_free(&r);
}

/* md_step(m, n > 1): the fast kernel starts each next step inside the force
   pass, row by row; the lid moves every 8 steps */
static void test_many_steps_per_call(void)
{
    md_model f, r;
    TEST("md_step over many steps: fast = reference, bit for bit");
    CHECK(tk_scene(&f) == 0 && tk_scene(&r) == 0, "build the scene");
    r.reference_kernel = 1;
    CHECK(tk_run_chunks(&f, TK_STEPS, 8) == 0 && tk_run_chunks(&r, TK_STEPS, 8) == 0, "run: %s / %s", f.error,
          r.error);
    CHECK(f.nCrack > 0, "no crack");
    CHECK(tk_same(&f, &r), "fast and reference differ over md_step(m, 8)");
    CHECK(tk_mirrors_exact(&f), "a slot and its mirror are not exact opposites");
#ifdef _OPENMP
    {
        md_model t;
        int before = omp_get_max_threads();
        omp_set_num_threads(2);
        CHECK(tk_scene(&t) == 0 && tk_run_chunks(&t, TK_STEPS, 8) == 0, "run, 2 threads");
        omp_set_num_threads(before);
        CHECK(tk_same(&f, &t), "1 and 2 threads differ over md_step(m, 8)");
        md_model_free(&t);
    }
#endif
    md_model_free(&f);
    md_model_free(&r);
}

static void test_threads_same_bits(void)
{
#ifdef _OPENMP
    md_model a, b;
    int before = omp_get_max_threads();
    TEST("1 and 2 threads: the same bits");
    omp_set_num_threads(1);
    CHECK(tk_scene(&a) == 0 && tk_run(&a, TK_STEPS) == 0, "run, 1 thread: %s", a.error);
    omp_set_num_threads(2);
    CHECK(tk_scene(&b) == 0 && tk_run(&b, TK_STEPS) == 0, "run, 2 threads: %s", b.error);
    omp_set_num_threads(before);
    CHECK(tk_same(&a, &b), "1 and 2 threads differ");
    md_model_free(&a);
    md_model_free(&b);
#else
    TEST("1 and 2 threads: skipped (built without OpenMP)");
#endif
}

static void test_rebuild_every_step(void)
{
    md_model a, b;
    TEST("nBall rebuilt every step: the same bits as rebuilt when needed");
    CHECK(tk_scene(&a) == 0 && tk_scene(&b) == 0, "build the scene");
    b.rebuild_every_step = 1;
    CHECK(tk_run(&a, TK_STEPS) == 0 && tk_run(&b, TK_STEPS) == 0, "run: %s / %s", a.error, b.error);
    CHECK(b.nRebuild > a.nRebuild + TK_STEPS / 2, "rebuilds %d vs %d", b.nRebuild, a.nRebuild);
    CHECK(tk_same(&a, &b), "rebuild every step changes the result");
    md_model_free(&a);
    md_model_free(&b);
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

/* The unbonded variant, big enough that two threads really split the rows
   (MD__OMP_MIN_ROWS), so rows next to the other block sum their mirror
   slots: 12 x 12 x 10 loose balls of radius ratio 2 on a jittered lattice,
   thrown at a floor of walls and at each other (random velocities), with
   friction and no explicit moves. Contacts close, slide and open, and nBall
   is rebuilt inside md_step calls of 50 steps. In this variant the
   fast kernel writes the normal part of a slot only in the last step of a
   call, so the slot arrays are compared too. */
static int tk_loose(md_model *m)
{
    enum { NX = 12, NZ = 10, NF = 14 };
    const double R = 0.005, sp = 2.6 * R;
    static md_real X[NX * NX * NZ], Y[NX * NX * NZ], Z[NX * NX * NZ], Rr[NX * NX * NZ];
    md_obj o;
    md_material soft;
    md_model_desc desc = md_default_model_desc();
    unsigned seed = 7;
    int i, j, k, n = 0, mat;
    double u[6];
    desc.gravity = 9.8;
    md_material_init(&soft, "soft", 1e7, 0.2, 1e4, 1e5, 0.6, 2600, 0.01); /* dT 10x the rock's */
    if (md_model_init(m, &desc) != MD_OK || md_add_material(m, &soft, &mat) != MD_OK) return 1;
    for (i = 0; i < NF; i++)
        for (j = 0; j < NF; j++) { X[n] = (i - 1) * 2 * R; Y[n] = (j - 1) * 2 * R; Z[n] = -R; Rr[n] = R; n++; }
    o.n = n; o.x = X; o.y = Y; o.z = Z; o.r = Rr; o.groupId = NULL;
    if (md_add_elements(m, &o, mat, MD_WALL, NULL) != MD_OK) return 1;
    n = 0;
    for (k = 0; k < NZ; k++)
        for (j = 0; j < NX; j++)
            for (i = 0; i < NX; i++) {
                int q;
                for (q = 0; q < 4; q++) { seed = seed * 1664525u + 1013904223u; u[q] = (seed >> 8) / 16777216.0; }
                Rr[n] = R * (0.6 + 0.6 * u[0]);
                X[n] = i * sp + 0.1 * R * u[1]; Y[n] = j * sp + 0.1 * R * u[2]; Z[n] = 1.5 * R + k * sp + 0.1 * R * u[3];
                n++;
            }
    o.n = n;
    if (md_add_elements(m, &o, mat, MD_MODEL, NULL) != MD_OK) return 1;
    if (md_set_standard_dt(m) != MD_OK) return 1;
    for (i = 0; i < m->mNum; i++) {
        for (k = 0; k < 3; k++) { seed = seed * 1664525u + 1013904223u; u[k] = (seed >> 8) / 16777216.0 - 0.5; }
        m->mVX[i] = 2 * u[0]; m->mVY[i] = 2 * u[1]; m->mVZ[i] = -1 + 2 * u[2];
    }
    return 0;
}

/* the slot arrays of the unbonded variant, value for value (a mirror slot
   may hold -0 where the reference kernel wrote +0) */
static int tk_same_slots(const md_model *a, const md_model *b)
{
    size_t n = (size_t)a->mNum * a->nCol, s;
    if (a->nCol != b->nCol || memcmp(a->nBall, b->nBall, n * sizeof(int))) return 0;
    if (memcmp(a->cFilter, b->cFilter, n) || memcmp(a->tFilter, b->tFilter, n)) return 0;
    for (s = 0; s < n; s++)
        if (a->nFnX[s] != b->nFnX[s] || a->nFnY[s] != b->nFnY[s] || a->nFnZ[s] != b->nFnZ[s] ||
            a->nFsX[s] != b->nFsX[s] || a->nFsY[s] != b->nFsY[s] || a->nFsZ[s] != b->nFsZ[s])
            return 0;
    return 1;
}

/* run the loose scene in 16 md_step calls of 50 steps; bonded: after the
   eighth call, bond every pair then in contact (md_connect_all), so the
   rest runs the bonded variant and bonds break */
static int tk_loose_run(md_model *m, int bonded)
{
    int s;
    for (s = 0; s < 16; s++) {
        if (bonded && s == 8 && md_connect_all(m, 0) != MD_OK) return 1;
        if (md_step(m, 50) != MD_OK) return 1;
    }
    return 0;
}

static void test_loose_variant(int bonded)
{
    md_model f, r;
    md_energies e;
    int s, contacts = 0;
    TEST(bonded ? "bonds made mid-run, cracks: fast (1 and 2 threads) = reference, slots included"
                : "no bonds, no moves: fast (1 and 2 threads) = reference, slots included");
    CHECK(tk_loose(&f) == 0 && tk_loose(&r) == 0, "build: %s", f.error);
    r.reference_kernel = 1;
    CHECK(f.mNum >= 1024, "%d actives: too few for two blocks", f.mNum);
    CHECK(tk_loose_run(&f, bonded) == 0 && tk_loose_run(&r, bonded) == 0, "run: %s / %s", f.error, r.error);
    md_energy(&f, &e);
    for (s = 0; s < f.mNum * f.nCol; s++) contacts += f.cFilter[s];
    /* the scene must do what it claims: rebuilds inside calls, contacts now,
       sliding, and with bonds, cracks */
    CHECK(f.nRebuild > 2 && contacts > 50 && e.heat[MD_HEAT_FRICTION] > 0, "rebuilds %d, contact slots %d, heat %g",
          f.nRebuild, contacts, e.heat[MD_HEAT_FRICTION]);
    if (bonded) CHECK(f.nCrack > 10 && f.bFilter, "%lld cracks", (long long)f.nCrack);
    CHECK(tk_same(&f, &r) && tk_same_slots(&f, &r), "fast and reference differ");
    CHECK(f.nCrack == r.nCrack, "crack logs differ: %lld vs %lld", (long long)f.nCrack, (long long)r.nCrack);
    CHECK(tk_mirrors_exact(&f), "a slot and its mirror are not exact opposites");
#ifdef _OPENMP
    {
        md_model t;
        int before = omp_get_max_threads();
        omp_set_num_threads(2);
        CHECK(tk_loose(&t) == 0 && tk_loose_run(&t, bonded) == 0, "run, 2 threads: %s", t.error);
        omp_set_num_threads(before);
        CHECK(tk_same(&f, &t) && tk_same_slots(&f, &t), "1 and 2 threads differ");
        md_model_free(&t);
    }
#endif
    md_model_free(&f);
    md_model_free(&r);
}

/* md_step measures the drift from the last build only when its bound (the
   last measurement plus the longest step of each step since) passes
   dSide / 2, and always in a call's first step. So one call of 800 steps
   must rebuild at the same steps as 800 calls of one step, which measure
   every step: the same rebuild count and the same bits. */
static void test_drift_bound(void)
{
    md_model a, b;
    int s;
    TEST("drift measured only when its bound says so: md_step(m, 800) = 800 x md_step(m, 1)");
    CHECK(tk_loose(&a) == 0 && tk_loose(&b) == 0, "build: %s", a.error);
    CHECK(md_step(&a, 800) == MD_OK, "run: %s", a.error);
    for (s = 0; s < 800; s++)
        if (md_step(&b, 1) != MD_OK) break;
    CHECK(s == 800, "step %d: %s", s, b.error);
    /* the scene must rebuild inside the long call, more than once */
    CHECK(a.nRebuild > 3, "only %d rebuilds", a.nRebuild);
    CHECK(a.nRebuild == b.nRebuild, "rebuilds %d in one call, %d in single steps", a.nRebuild, b.nRebuild);
    CHECK(tk_same(&a, &b) && tk_same_slots(&a, &b), "one call and single steps differ");
    md_model_free(&a);
    md_model_free(&b);
}

/* contact slots of row i */
static int tk_contacts_of(const md_model *m, int i)
{
    int s, n = 0;
    for (s = 0; s < m->nCol; s++) n += m->cFilter[(size_t)i * m->nCol + s];
    return n;
}

/* The uniform shortcut (one material: the law takes every pair's Kn, Ks,
   mu from values worked out once per pass) against the reference kernel,
   which never takes it; then one element made stiffer between two md_step
   calls: md_step must see it and leave the shortcut, or that element's
   pairs get the old stiffness and the kernels part. */
static void test_uniform_shortcut(void)
{
    md_model f, r;
    int i, e;
    TEST("uniform stiffness shortcut: same bits as the reference, and left when an element changes");
    CHECK(tk_scene(&f) == 0 && tk_scene(&r) == 0, "build: %s", f.error);
    r.reference_kernel = 1;
    /* md_step alone: no moves, so the kernel takes the shortcut (it is
       compiled only into the variants without clumps or moves) */
    CHECK(md_step(&f, 300) == MD_OK && md_step(&r, 300) == MD_OK, "run: %s / %s", f.error, r.error);
    CHECK(f.in->uniformK == 1, "one material, but the shortcut is off");
    CHECK(tk_same(&f, &r), "fast (shortcut) and reference differ");
    /* the element with the most contact slots, so the change matters */
    for (e = 0, i = 1; i < f.mNum; i++)
        if (tk_contacts_of(&f, i) > tk_contacts_of(&f, e)) e = i;
    CHECK(tk_contacts_of(&f, e) > 0, "no contacts after 300 steps");
    f.aKN[e] *= 1.5; r.aKN[e] *= 1.5;
    f.aKS[e] *= 0.5; r.aKS[e] *= 0.5;
    CHECK(md_step(&f, 300) == MD_OK && md_step(&r, 300) == MD_OK, "run on: %s / %s", f.error, r.error);
    CHECK(f.in->uniformK == 0, "element %d is stiffer, but the shortcut is still on", e);
    CHECK(tk_same(&f, &r), "fast and reference differ after the change");
    md_model_free(&f);
    md_model_free(&r);
}

static void run_kernel_tests(void)
{
    printf("kernel\n");
    test_fast_vs_reference();
    test_many_steps_per_call();
    test_threads_same_bits();
    test_rebuild_every_step();
    test_bar_breaks();
    test_loose_variant(0);
    test_loose_variant(1);
    test_drift_bound();
    test_uniform_shortcut();
}
