/* tools/block_scene.h - the block scene of docs/bench/README.md (its LAMMPS
   deck: tools/lammps_block.in), for tools/bench.c and tools/sweep.c
   (include after matdem.h).
   4 NX^3 spheres d = 0.01 m on an FCC lattice (neighbours touching), rho
   2650, pair kn = ks = 2e5 N/m (element 4e5), friction 0.5, no bonds, no
   damping, g = 9.81, dt = 1e-5; the floor is one wall element under each
   bottom-layer sphere (radius 0.005, centre z = -0.01), so every bottom
   sphere touches the plane z = -0.005 of LAMMPS's wall/gran zplane.
   shear and track_energy are the model description's switches. Returns 0
   on success. */
#ifndef MD_TOOLS_BLOCK_SCENE_H
#define MD_TOOLS_BLOCK_SCENE_H
#include <stdlib.h>

/* make *m from desc d with the elements o (model) and w (walls), then give
   every element the scene's own contact values: stiffness kn (times R/R0
   when scaled, MatDEM's radius scaling), friction mu, sphere mass of
   density rho. buf (holding o and w) is freed. 0 on success. */
static inline int scene_model(md_model *m, const md_model_desc *d, const md_obj *o, const md_obj *w,
                              md_real *buf, double R0, double kn, double mu, double rho, int scaled)
{
    md_material any;
    int e, mat, bad;
    md_model_init(m, d);
    md_material_init(&any, "any", 1e9, 0.2, 1e6, 1e7, 0.6, rho, 2 * R0);
    md_add_material(m, &any, &mat);
    bad = md_add_elements(m, o, mat, MD_MODEL, NULL) || md_add_elements(m, w, mat, MD_WALL, NULL);
    free(buf);
    if (bad) return 1;
    for (e = 0; e < m->aNum - 1; e++) {
        const double k = scaled ? kn * m->aR[e] / R0 : kn;
        m->aKN[e] = (md_real)k; m->aKS[e] = (md_real)k; m->aMUp[e] = (md_real)mu;
    }
    for (e = 0; e < m->mNum; e++)
        m->mM[e] = (md_real)(rho * 4.0 / 3.0 * MD__PI * m->aR[e] * m->aR[e] * m->aR[e]);
    return 0;
}

/* the block's floor: wall elements (plane 0) or a plane wall (plane 1) */
static int build_block_floor(md_model *m, int NX, int shear, int track_energy, int plane);
static int build_block(md_model *m, int NX, int shear, int track_energy)
{
    return build_block_floor(m, NX, shear, track_energy, 0);
}

static int build_block_floor(md_model *m, int NX, int shear, int track_energy, int plane)
{
    const double R = 0.005, a = sqrt(2.0) * 0.01, rho = 2650, kn = 4e5, mu = 0.5, g = 9.81;
    const double basis[4][3] = {{0, 0, 0}, {0.5, 0.5, 0}, {0.5, 0, 0.5}, {0, 0.5, 0.5}};
    int n = 4 * NX * NX * NX, nf = 2 * NX * NX, i, j, k, b, e = 0, f = 0;
    md_model_desc d = md_default_model_desc();
    md_obj o, w;
    md_real *buf = (md_real *)malloc(sizeof(md_real) * 4 * (size_t)(n + nf));
    if (!buf) return 1;
    o.x = buf; o.y = buf + n; o.z = buf + 2 * n; o.r = buf + 3 * n; o.groupId = NULL;
    w.x = buf + 4 * n; w.y = w.x + nf; w.z = w.y + nf; w.r = w.z + nf; w.groupId = NULL;
    for (i = 0; i < NX; i++)
        for (j = 0; j < NX; j++)
            for (k = 0; k < NX; k++)
                for (b = 0; b < 4; b++) {
                    o.x[e] = (md_real)((i + basis[b][0]) * a); o.y[e] = (md_real)((j + basis[b][1]) * a);
                    o.z[e] = (md_real)((k + basis[b][2]) * a); o.r[e] = (md_real)R;
                    if (k == 0 && basis[b][2] == 0) {
                        w.x[f] = o.x[e]; w.y[f] = o.y[e]; w.z[f] = (md_real)(-2 * R); w.r[f] = (md_real)R; f++;
                    }
                    e++;
                }
    o.n = n; w.n = plane ? 0 : nf;
    d.gravity = g;
    d.damping_rate = 0;
    d.shear = shear;
    d.track_energy = track_energy;
    if (scene_model(m, &d, &o, &w, buf, R, kn, mu, rho, 0)) return 1;
    for (e = 0; e < m->mNum; e++) {
        m->mVis[e] = 0;
        m->mGZ[e] = -m->mM[e] * (md_real)g;
    }
    if (plane) { /* at LAMMPS's zplane; the element values of the scene at R */
        const double p[3] = {0, 0, -R}, up[3] = {0, 0, 1};
        md_material floor;
        int mat;
        md_material_init(&floor, "floor", 1e9, 0.2, 1e6, 1e7, 0.6, rho, 2 * R);
        floor.kn = floor.ks = kn;
        floor.mup = mu;
        if (md_add_material(m, &floor, &mat) != MD_OK || md_add_plane(m, p, up, mat, NULL) != MD_OK) return 1;
    }
    m->dT = 1e-5;
    return md_set_nearby_ball(m) != MD_OK;
}

/* The block on a plane wall (md_add_plane at z = -0.005, LAMMPS's
   wall/gran zplane) instead of the floor of wall elements: the plane's
   material has the element values kn = ks = 4e5 N/m at R = 0.005 m and
   friction 0.5, so a sphere on it has the pair kn 2e5 of a sphere on a
   wall element. 0 on success. */
static inline int build_block_plane(md_model *m, int NX, int shear, int track_energy)
{
    return build_block_floor(m, NX, shear, track_energy, 1);
}

/* The block, bonded (md_connect_all) and loaded like a uniaxial test: the
   top layer carries a platen body force of 1e3 times its weight. 0 on
   success. */
static inline int build_bonded(md_model *m, int NX)
{
    int e;
    md_real ztop = -1e30;
    if (build_block(m, NX, 1, 1) || md_connect_all(m, 1e-9)) return 1;
    for (e = 0; e < m->mNum; e++) if (m->aZ[e] > ztop) ztop = m->aZ[e];
    for (e = 0; e < m->mNum; e++)
        if (m->aZ[e] > ztop - 1e-9) m->mGZ[e] *= 1e3;
    return 0;
}

/* elements e0.. of o on an nx x ny x nz lattice of spacing sp from (x0, y0,
   z0), each moved by up to 0.05 R along each axis, radii R (rmin + rspan u),
   u uniform in [0, 1); *seed is a linear congruential generator's state */
static inline void scene_jittered(md_obj *o, int nx, int ny, int nz, double sp, double x0, double y0, double z0,
                                  double R, double rmin, double rspan, unsigned *seed)
{
    int i, j, k, e = 0;
    for (k = 0; k < nz; k++)
        for (j = 0; j < ny; j++)
            for (i = 0; i < nx; i++, e++) {
                double u[4];
                int q;
                for (q = 0; q < 4; q++) { *seed = *seed * 1664525u + 1013904223u; u[q] = (*seed >> 8) / 16777216.0; }
                o->r[e] = (md_real)(R * (rmin + rspan * u[0]));
                o->x[e] = (md_real)(x0 + i * sp + 0.1 * R * (u[1] - 0.5));
                o->y[e] = (md_real)(y0 + j * sp + 0.1 * R * (u[2] - 0.5));
                o->z[e] = (md_real)(z0 + k * sp + 0.1 * R * (u[3] - 0.5));
            }
}

/* A random polydisperse pile: about 4 NX^3 elements, radii 0.6 .. 1.4 of
   0.005 m (ratio 2.3), on a jittered cubic lattice with room between them,
   falling under gravity onto the same kind of floor, with MatDEM damping
   (vRate 0.02) and friction 0.5; standard dT. 0 on success. */
static inline int build_pile(md_model *m, int NX)
{
    const double R = 0.005, sp = 2.0 * 1.4 * R * 1.05, rho = 2650, kn = 4e5, mu = 0.5;
    const int nx = (int)ceil(pow(4.0 * NX * NX * NX / 2.0, 1.0 / 3.0)), nz = 2 * nx;
    int n = nx * nx * nz, nf, i, j, e;
    unsigned seed = 12345;
    md_model_desc d = md_default_model_desc();
    md_obj o, w;
    const int fw = (int)ceil(nx * sp / (1.6 * R)) + 2;
    md_real *buf;
    nf = fw * fw;
    buf = (md_real *)malloc(sizeof(md_real) * 4 * (size_t)(n + nf));
    if (!buf) return 1;
    o.x = buf; o.y = buf + n; o.z = buf + 2 * n; o.r = buf + 3 * n; o.groupId = NULL;
    w.x = buf + 4 * n; w.y = w.x + nf; w.z = w.y + nf; w.r = w.z + nf; w.groupId = NULL;
    scene_jittered(&o, nx, nx, nz, sp, 0, 0, 2 * R, R, 0.6, 0.8, &seed);
    for (j = 0, e = 0; j < fw; j++)
        for (i = 0; i < fw; i++, e++) {
            w.x[e] = (md_real)((i - 1) * 1.6 * R); w.y[e] = (md_real)((j - 1) * 1.6 * R);
            w.z[e] = (md_real)(-R); w.r[e] = (md_real)R;
        }
    o.n = n; w.n = nf;
    d.gravity = 9.81;
    d.damping_rate = 0.02;
    if (scene_model(m, &d, &o, &w, buf, R, kn, mu, rho, 1)) return 1;
    if (md_set_gravity(m, 9.81) || md_set_damping(m, 0.02) || md_set_standard_dt(m)) return 1;
    return md_set_nearby_ball(m) != MD_OK;
}

/* A clump slope: about 4 NX^3 elements (a 2NX x NX x 2NX jittered lattice,
   radii 0.8 .. 1 of 0.005 m) made into irregular clumps of 2..8 elements
   (md_create_clump, md_set_clump), on a plane of wall elements tilted 30
   degrees, sliding down it under gravity with friction, no damping;
   standard dT. The kernel runs its clump variant: bonds, shear springs and
   clump overlaps. 0 on success. */
static inline int build_slope(md_model *m, int NX)
{
    const double R = 0.005, rho = 2650;
    const int nx = 2 * NX, ny = NX, nz = 2 * NX, n = nx * ny * nz;
    double plate[3];
    unsigned seed = 4242;
    int k, mat;
    md_model_desc d = md_default_model_desc();
    md_material soft;
    md_obj o, w;
    md_real *buf = (md_real *)malloc(sizeof(md_real) * 4 * (size_t)n);
    if (!buf) return 1;
    o.x = buf; o.y = buf + n; o.z = buf + 2 * n; o.r = buf + 3 * n; o.groupId = NULL; o.n = n;
    scene_jittered(&o, nx, ny, nz, 2 * R, 4 * R, 2 * R, 2.05 * R, R, 0.8, 0.2, &seed);
    /* the plane (MatDEM's denseModel plate at Rrate 0.8) under the packing
       and as far again down the slope, then both turned about Y */
    plate[0] = 2 * R * (2 * nx + 4); plate[1] = 2 * R * (ny + 2); plate[2] = 0;
    d.gravity = 9.81;
    d.damping_rate = 0;
    if (md_model_init(m, &d) != MD_OK) { free(buf); return 1; }
    md_material_init(&soft, "soft rock", 1e8, 0.2, 1e5, 1e6, 0.6, rho, 2 * R);
    if (md_add_material(m, &soft, &mat) != MD_OK || md_dense_model(0.8, R, MD_SHAPE_BOX, plate, &w) != MD_OK) {
        free(buf);
        return 1;
    }
    md_obj_rotate(&w, 'y', 30);
    md_obj_rotate(&o, 'y', 30);
    k = md_add_elements(m, &w, mat, MD_WALL, NULL) || md_add_elements(m, &o, mat, MD_MODEL, NULL);
    md_dense_free(&w);
    free(buf);
    if (k) return 1;
    if (md_create_clump(m, 0, NULL, 0.5, 7u, NULL) || md_set_clump(m, 0, NULL) || md_set_standard_dt(m)) return 1;
    return 0;
}

#endif
