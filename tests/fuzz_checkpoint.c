/* libFuzzer target for the checkpoint loader (make fuzz):
     clang -fsanitize=fuzzer,address,undefined -DFUZZING_BUILD_MODE_UNSAFE_FOR_PRODUCTION
   Checksums are not enforced in that mode so mutations reach the parsers
   behind them. Properties: loading never crashes or reads out of bounds;
   a model that loads saves to bytes that load again and save identically;
   it can be drawn, and stepped when its dT is stable.
   Built with -DFUZZ_MAKE_SEEDS instead it is a program writing the seed
   checkpoints of tests/corpus/. */
#define MATDEM_IMPLEMENTATION
#include "matdem.h"
#include <stdlib.h>
#include <string.h>

#include "sink.h"

#ifndef FUZZ_MAKE_SEEDS
/* Stepping is tried only on models whose real-valued arrays are all finite
   and moderate: a saved model may legitimately hold NaN (saved after it blew
   up, to look at it), and md_step on NaN positions is the core watchdog's
   business (its grid casts NaN to int: reported, not the loader's). */
static int fz_sane(md_model *m)
{
    md__field f[MD__MAX_FIELDS];
    int t, k, n;
    size_t e, count;
    for (t = 0; t < 3; t++) {
        n = t == 0 ? md__a_fields(m, f) : t == 1 ? md__m_fields(m, f) : md__slot_fields(m, f, 0);
        count = t == 0 ? (size_t)m->aNum : t == 1 ? (size_t)m->mNum : (size_t)m->mNum * m->nCol;
        for (k = 0; k < n; k++) {
            const md_real *p = (const md_real *)md__fget(f[k]);
            if (f[k].size != sizeof(md_real) || strcmp(f[k].name, "nBall") == 0) continue;
            for (e = 0; e < count; e++)
                if (!(fabs(p[e]) < 1e30)) return 0;
        }
    }
    return fabs(m->dSide) < 1e30 && m->aNum < 300;
}

int LLVMFuzzerTestOneInput(const unsigned char *data, size_t size);
int LLVMFuzzerTestOneInput(const unsigned char *data, size_t size)
{
    md_model m, m2;
    md_model_init(&m, NULL);
    if (md_checkpoint_load_memory(&m, data, size) == MD_OK) {
        tf_sink a = {NULL, 0, 0}, b = {NULL, 0, 0};
        md_view v = md_default_view(&m);
        md_image img = {0, 0, NULL};
        if (md_checkpoint_write(&m, tf_sink_write, &a) != MD_OK) __builtin_trap();
        md_model_init(&m2, NULL);
        if (md_checkpoint_load_memory(&m2, a.p, a.n) != MD_OK) __builtin_trap();
        if (md_checkpoint_write(&m2, tf_sink_write, &b) != MD_OK || a.n != b.n || memcmp(a.p, b.p, a.n) != 0) __builtin_trap();
        md_model_free(&m2);
        free(a.p); free(b.p);
        v.width = v.height = 40;
        v.field = MD_FIELD_VELOCITY; v.show_bonds = v.show_cracks = 1;
        v.element = m.mNum > 0 ? 0 : -1;
        md_render(&m, &v, &img, NULL);
        md_image_free(&img);
        if (fz_sane(&m) && m.dT > 0 && m.dT <= md_standard_dt(&m)) md_step(&m, 2);
    }
    md_model_free(&m);
    return 0;
}
#else
#include <stdio.h>
static void seed(md_model *m, const char *path)
{
    tf_sink s = {NULL, 0, 0};
    FILE *f = fopen(path, "wb");
    md_checkpoint_write(m, tf_sink_write, &s);
    if (f) { fwrite(s.p, 1, s.n, f); fclose(f); }
    printf("%s: %zu bytes\n", path, s.n);
    free(s.p);
    md_model_free(m);
}

static void block(md_model *m, int nx, int nz, int walls, double v)
{
    md_material mat;
    md_real x[64], y[64], z[64], r[64];
    md_obj o;
    int i, k, n = 0, id;
    md_material_init(&mat, "rock", 1e9, 0.2, 1e6, 1e7, 0.6, 2600, 0.01);
    md_add_material(m, &mat, &id);
    for (k = 0; k < nz; k++)
        for (i = 0; i < nx; i++) { x[n] = 0.01 * i + 0.005 * (k & 1); y[n] = 0; z[n] = 0.005 + 0.00866 * k; r[n++] = 0.005; }
    o.n = n; o.x = x; o.y = y; o.z = z; o.r = r; o.groupId = NULL;
    md_add_elements(m, &o, id, MD_MODEL, NULL);
    for (i = 0, n = 0; i < walls; i++) { x[n] = 0.01 * i; y[n] = 0; z[n] = -0.005; r[n++] = 0.005; }
    o.n = n;
    md_add_elements(m, &o, id, MD_WALL, NULL);
    md_connect_all(m, 1e-9);
    md_set_standard_dt(m);
    for (i = 0; i < m->mNum; i++) m->mVZ[i] = (md_real)v;
    md_energy_reset(m);
    md_step(m, 300);
}

int main(void)
{
    md_model m;
    md_model_desc d = md_default_model_desc();
    md_model_init(&m, NULL);
    seed(&m, "tests/corpus/seed_empty.mdck");
    d.dims = 2;
    md_model_init(&m, &d);
    block(&m, 3, 2, 4, -2.0); /* bonds, shear, cracks */
    seed(&m, "tests/corpus/seed_2d_cracks.mdck");
    d.dims = 3; d.shear = 0; d.track_energy = 0;
    md_model_init(&m, &d);
    block(&m, 2, 2, 3, -0.1); /* no shear arrays, no energy arrays */
    seed(&m, "tests/corpus/seed_3d_plain.mdck");
    d = md_default_model_desc();
    md_model_init(&m, &d);
    block(&m, 0, 0, 2, 0); /* walls only */
    seed(&m, "tests/corpus/seed_walls.mdck");
    /* the group table (GRPS): groups with a material, a protected one, an
       empty one and a force cut; a domain and a pending prime in MODL */
    d = md_default_model_desc();
    d.dims = 2;
    md_model_init(&m, &d);
    block(&m, 3, 2, 4, -0.5);
    {
        const int lo[3] = {0, 1, 2}, hi[3] = {3, 4, 5}, walls[4] = {6, 7, 8, 9};
        const double dlo[3] = {-1, -1, -1}, dhi[3] = {1, 1, 1};
        md_add_group(&m, "lower", 3, lo);
        md_add_group(&m, "upper", 3, hi);
        md_add_group(&m, "floor", 4, walls);
        md_add_group(&m, "none", 0, NULL);
        md_set_group_mat(&m, "floor", 0);
        md_protect_group(&m, "floor", 1);
        md_remove_group_force(&m, "lower", "upper");
        md_set_domain(&m, dlo, dhi);
    }
    seed(&m, "tests/corpus/seed_groups.mdck");
    return 0;
}
#endif
