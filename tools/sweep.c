/* tools/sweep: speed against error (docs/speed_vs_error.md).

   For each scene the time step runs over 1/4, 1/2, 1, 2, 4 (and 5, which the
   watchdog refuses: the row says so) x the standard
   step, taken as the UNROUNDED min element period / 50 (md_standard_dt rounds
   it down to one digit; the watchdog's limit is exactly 4 x the unrounded
   value). Every row gives the speed of the stepping loop (element-steps/s,
   median of --repeat interleaved runs, setup and read-back excluded) and
   errors against answers that do not come from a cheaper run:

     impact    two equal elements, head on, no damping: contact duration
               against pi sqrt(m* / k) (crossing times of the gap interpolated
               linearly between steps) and |e - 1|, e the restitution.
     energy    a kicked bonded FCC block (108 elements), no damping, no
               gravity: max |E - E0| / E0 over 2000 standard steps of time,
               and the envelope of the last tenth over the first (drift: 1).
     heap      100 elements, radii uniform in 0.7..1.3 R, dropped on a floor
               of wall elements with friction and damping: max energy budget
               error (md_energies.budget_relative), and the RMS distance of
               the final positions from a double run at 1/8 dT, over R.
     uniaxial  a bonded FCC block (108 elements) between a wall floor and a
               wall top layer that md_move_elements pushes down to a strain
               of 2e-4, damped: E = slope of top stress against strain over
               the second half of the loading, against the same run at 1/8 dT
               in double; and the energy budget error (external work booked).

   The 1/8 dT references are computed by the double build and written to
   out/sweep/reference.txt; the float build (same source, compiled with
   -DMATDEM_REAL=float as build/sweep_float) reads them, so its errors are
   against double. A step the watchdog refuses is a row with its reason.

   Then "pay only for what is used" on the block scene of tools/bench (its
   builder is copied here): default (shear on, energy on, no damping, no
   bonds, watchdog on) against one change at a time; element-steps/s and the
   bytes of the model's arrays, with ratios to the default.

   Usage: sweep [--quick] [--repeat K] [--csv] [--out DIR] [--no-pay]
          sweep --plot [--out DIR]     merge DIR/sweep_double.csv and
                                       DIR/sweep_float.csv into DIR/sweep.csv
                                       and draw DIR/error_vs_speed.png
   One thread (timings on a shared machine; small scenes step on one thread
   anyway). */
#define _POSIX_C_SOURCE 200809L /* clock_gettime, mkdir under -std=c99 */
#define MATDEM_IMPLEMENTATION
#include "matdem.h"
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#ifdef _OPENMP
#include <omp.h>
#endif

#define REAL_NAME (sizeof(md_real) == sizeof(float) ? "float" : "double")
/* 5 x is past the watchdog's limit (4 x): its rows show the refusal */
#define N_FACTORS 6
static const double g_factors[N_FACTORS] = {0.25, 0.5, 1, 2, 4, 5};
static int g_quick;
static char g_out[256] = "out/sweep";

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

static double median(double *v, int n)
{
    qsort(v, (size_t)n, sizeof *v, cmp_double);
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

/* a small deterministic generator: uniform in [-0.5, 0.5) */
static double rnd(unsigned *s)
{
    *s = *s * 1664525u + 1013904223u;
    return (*s >> 8) / 16777216.0 - 0.5;
}

/* ---------------------------------------------------------------------------
   Scene helpers
   --------------------------------------------------------------------------- */
/* the rock of the tests: E 1 GPa, nu 0.2, 1 cm elements */
static int new_model(md_model *m, double g)
{
    md_model_desc d = md_default_model_desc();
    md_material mat;
    int id;
    d.gravity = g;
    d.damping_rate = 0;
    md_model_init(m, &d);
    md_material_init(&mat, "rock", 1e9, 0.2, 1e6, 1e7, 0.6, 2600, 0.01);
    md_add_material(m, &mat, &id);
    return id;
}

/* n elements from double coordinates (md_real may be float) */
static md_result add(md_model *m, int n, const double *x, const double *y, const double *z, const double *r,
                     md_kind kind)
{
    md_real *b = (md_real *)malloc(sizeof(md_real) * 4 * (size_t)(n > 0 ? n : 1));
    md_obj o;
    md_result res;
    int e;
    if (!b) return MD_ERR_NOMEM;
    o.n = n; o.x = b; o.y = b + n; o.z = b + 2 * n; o.r = b + 3 * n; o.groupId = NULL;
    for (e = 0; e < n; e++) {
        o.x[e] = (md_real)x[e]; o.y[e] = (md_real)y[e]; o.z[e] = (md_real)z[e]; o.r[e] = (md_real)r[e];
    }
    res = md_add_elements(m, &o, 0, kind, NULL);
    free(b);
    return res;
}

/* the standard step before MatDEM's rounding: min element period / 50 */
static double t50(const md_model *m)
{
    double t = 0;
    int i;
    for (i = 0; i < m->mNum; i++) {
        double ti = md_element_period(m, i);
        if (ti > 0 && (t == 0 || ti < t)) t = ti;
    }
    return t / 50;
}

/* FCC lattice of nx^3 cells, element diameter 0.01 m, neighbours touching,
   plus (walls) one wall element under each bottom-layer and above each
   top-layer element, touching it. Returns the number of top walls; their ids
   are the last ones. */
static int fcc_block(md_model *m, int nx, int walls)
{
    static const double b[4][3] = {{0, 0, 0}, {0.5, 0.5, 0}, {0.5, 0, 0.5}, {0, 0.5, 0.5}};
    const double a = sqrt(2.0) * 0.01, R = 0.005, ztop = (nx - 0.5) * a;
    int n = 4 * nx * nx * nx, i, j, k, q, e = 0, nf = 0, nt = 0;
    double *x = (double *)malloc(sizeof(double) * 4 * (size_t)n * 2);
    double *y = x + n, *z = y + n, *r = z + n;
    double *wx = r + n, *wy = wx + n / 2, *wz = wy + n / 2, *wr = wz + n / 2;
    for (i = 0; i < nx; i++)
        for (j = 0; j < nx; j++)
            for (k = 0; k < nx; k++)
                for (q = 0; q < 4; q++, e++) {
                    x[e] = (i + b[q][0]) * a; y[e] = (j + b[q][1]) * a; z[e] = (k + b[q][2]) * a; r[e] = R;
                }
    add(m, n, x, y, z, r, MD_MODEL);
    if (walls) {
        for (e = 0; e < n; e++)
            if (z[e] == 0) { wx[nf] = x[e]; wy[nf] = y[e]; wz[nf] = -2 * R; wr[nf] = R; nf++; }
        add(m, nf, wx, wy, wz, wr, MD_WALL);
        for (e = 0; e < n; e++)
            if (fabs(z[e] - ztop) < 1e-9) { wx[nt] = x[e]; wy[nt] = y[e]; wz[nt] = ztop + 2 * R; wr[nt] = R; nt++; }
        add(m, nt, wx, wy, wz, wr, MD_WALL);
    }
    free(x);
    return nt;
}

/* what one run of a scene gives */
typedef struct run_out {
    md_result rc;
    char why[256];
    double seconds;      /* stepping loop only */
    double el_steps;     /* active elements x steps */
    double err[2];
    int elements;
    int64_t steps;
} run_out;

static void refused(run_out *o, md_model *m, md_result rc)
{
    const char *p = strstr(m->error, "md_step: ");
    o->rc = rc;
    snprintf(o->why, sizeof o->why, "%s", p ? p + 9 : m->error);
    o->err[0] = o->err[1] = NAN;
}

/* references from the 1/8 dT double runs */
typedef struct refs {
    int heap_n;
    double *hx, *hy, *hz;
    double uni_E;
    int have, from_file;
} refs;

/* ---------------------------------------------------------------------------
   (a) impact of two equal elements
   --------------------------------------------------------------------------- */
static void scene_impact(double factor, run_out *o)
{
    md_model m;
    const double R = 0.005, v0 = 0.5;
    double k, ms, tc, x[2], y[2] = {0, 0}, z[2] = {0, 0}, r[2] = {R, R}, gap0, prev, t_in = -1, t_out = -1, t0;
    int64_t s;
    md_result rc = MD_OK;
    new_model(&m, 0);
    /* contact starts after a fifth of the contact time */
    x[0] = 0; x[1] = 2 * R; /* placeholder; mass and stiffness need the elements */
    add(&m, 2, x, y, z, r, MD_MODEL);
    k = 0.5 * m.aKN[0];            /* pair stiffness: two equal springs in series */
    ms = 0.5 * m.mM[0];            /* reduced mass */
    tc = MD__PI * sqrt(ms / k);
    gap0 = 0.2 * v0 * tc;
    md_model_free(&m);
    new_model(&m, 0);
    x[0] = -R - 0.5 * gap0; x[1] = R + 0.5 * gap0;
    add(&m, 2, x, y, z, r, MD_MODEL);
    m.mVX[0] = (md_real)(v0 / 2); m.mVX[1] = (md_real)(-v0 / 2);
    m.dT = factor * t50(&m);
    md_set_nearby_ball(&m); /* setup, outside the timed loop */
    o->elements = m.mNum;
    o->seconds = 0;
    prev = (double)m.aX[1] - m.aX[0] - 2 * R;
    for (s = 0; s < 100000 && t_out < 0; s++) {
        double gap;
        t0 = now();
        rc = md_step(&m, 1);
        o->seconds += now() - t0;
        if (rc != MD_OK) break;
        gap = (double)m.aX[1] - m.aX[0] - ((double)m.aR[0] + m.aR[1]);
        /* crossings of gap = 0, linear between the two steps around them */
        if (t_in < 0 && prev > 0 && gap <= 0) t_in = m.time - m.dT * gap / (gap - prev);
        else if (t_in >= 0 && prev < 0 && gap >= 0) t_out = m.time - m.dT * gap / (gap - prev);
        prev = gap;
    }
    o->steps = s;
    o->el_steps = (double)s * m.mNum;
    if (rc != MD_OK) refused(o, &m, rc);
    else {
        o->rc = MD_OK;
        o->err[0] = fabs((t_out - t_in) - tc) / tc;
        o->err[1] = fabs(((double)m.mVX[1] - m.mVX[0]) / v0 - 1);
        if (t_out < 0) { o->rc = MD_ERR_STATE; snprintf(o->why, sizeof o->why, "no separation"); }
    }
    md_model_free(&m);
}

/* ---------------------------------------------------------------------------
   (b) kicked bonded FCC block, no damping: energy conservation
   --------------------------------------------------------------------------- */
static void scene_energy(double factor, run_out *o)
{
    md_model m;
    md_energies e;
    unsigned seed = 7;
    double mean[3] = {0, 0, 0}, err = 0, first = 0, last = 0, t0, dt;
    int i, every = factor >= 4 ? 1 : (int)(4 / factor + 0.5);
    int64_t s, n;
    md_result rc = MD_OK;
    new_model(&m, 0);
    fcc_block(&m, 3, 0);
    md_connect_all(&m, 5e-7); /* touching: 1e-4 R covers float rounding of the lattice */
    /* a random kick of 0.05 m/s (strain ~1e-4, far from breaking), no net momentum */
    for (i = 0; i < m.mNum; i++) {
        m.mVX[i] = (md_real)(0.05 * rnd(&seed)); m.mVY[i] = (md_real)(0.05 * rnd(&seed));
        m.mVZ[i] = (md_real)(0.05 * rnd(&seed));
        mean[0] += m.mVX[i]; mean[1] += m.mVY[i]; mean[2] += m.mVZ[i];
    }
    for (i = 0; i < m.mNum; i++) {
        m.mVX[i] -= (md_real)(mean[0] / m.mNum); m.mVY[i] -= (md_real)(mean[1] / m.mNum);
        m.mVZ[i] -= (md_real)(mean[2] / m.mNum);
    }
    dt = t50(&m);
    m.dT = factor * dt;
    n = (int64_t)((g_quick ? 1000 : 2000) / factor + 0.5);
    md_set_nearby_ball(&m);
    md_energy_reset(&m);
    o->elements = m.mNum;
    o->seconds = 0;
    /* samples at the same simulated times for every factor */
    for (s = 0; s < n; s += every) {
        double d;
        t0 = now();
        rc = md_step(&m, every);
        o->seconds += now() - t0;
        if (rc != MD_OK) break;
        md_energy(&m, &e);
        d = fabs(e.budget) / m.energy0;
        if (d > err) err = d;
        if (s < n / 10 && d > first) first = d;
        if (s >= n - n / 10 && d > last) last = d;
    }
    o->steps = s;
    o->el_steps = (double)s * m.mNum;
    if (rc != MD_OK) refused(o, &m, rc);
    else {
        o->rc = MD_OK;
        o->err[0] = err;
        o->err[1] = first > 0 ? last / first : NAN;
        if (m.nCrack) { o->rc = MD_ERR_STATE; snprintf(o->why, sizeof o->why, "%lld bonds broke", (long long)m.nCrack); }
    }
    md_model_free(&m);
}

/* ---------------------------------------------------------------------------
   (c) polydisperse heap settling on a floor, damped, with friction
   --------------------------------------------------------------------------- */
enum { HEAP_NX = 5, HEAP_LAYERS = 4 };
#define HEAP_TIME (g_quick ? 0.15 : 0.3) /* s of settling */

static void build_heap(md_model *m)
{
    const double R = 0.005, sp = 2.8 * R;
    double x[400], y[400], z[400], r[400];
    unsigned seed = 3;
    int i, j, k, n = 0, nw = (int)(HEAP_NX * sp / (1.6 * R)) + 4;
    new_model(m, 9.8);
    for (k = 0; k < HEAP_LAYERS; k++)
        for (j = 0; j < HEAP_NX; j++)
            for (i = 0; i < HEAP_NX; i++, n++) {
                r[n] = R * (1 + 0.6 * rnd(&seed));              /* 0.7 .. 1.3 R */
                x[n] = i * sp + 0.2 * R * rnd(&seed);
                y[n] = j * sp + 0.2 * R * rnd(&seed);
                z[n] = 1.6 * R + k * sp;
            }
    add(m, n, x, y, z, r, MD_MODEL);
    for (j = -2, n = 0; j < nw - 2; j++)
        for (i = -2; i < nw - 2; i++, n++) {
            x[n] = i * 1.6 * R; y[n] = j * 1.6 * R; z[n] = -R; r[n] = R;
        }
    add(m, n, x, y, z, r, MD_WALL);
    /* softer than the rock (kn / 100) so the heap lands in few steps, as in
       the tests' heap; damping 1 % of critical */
    for (i = 0; i < m->aNum - 1; i++) { m->aKN[i] *= 0.01f; m->aKS[i] *= 0.01f; }
    md_set_damping(m, 0.01);
}

static void scene_heap(double factor, run_out *o, const refs *ref, int keep, refs *out)
{
    md_model m;
    md_energies e;
    double err = 0, t0, meanR = 0, sum = 0;
    int i, chunk;
    int64_t s, n;
    md_result rc = MD_OK;
    build_heap(&m);
    m.dT = factor * t50(&m);
    n = (int64_t)(HEAP_TIME / m.dT + 0.5);
    chunk = (int)(n / 50 > 0 ? n / 50 : 1);
    md_set_nearby_ball(&m);
    md_energy_reset(&m);
    o->elements = m.mNum;
    o->seconds = 0;
    for (s = 0; s < n; s += chunk) {
        t0 = now();
        rc = md_step(&m, chunk);
        o->seconds += now() - t0;
        if (rc != MD_OK) break;
        md_energy(&m, &e);
        if (e.budget_relative > err) err = e.budget_relative;
    }
    o->steps = s;
    o->el_steps = (double)s * m.mNum;
    if (rc != MD_OK) { refused(o, &m, rc); md_model_free(&m); return; }
    o->rc = MD_OK;
    o->err[0] = err;
    for (i = 0; i < m.mNum; i++) meanR += m.aR[i] / m.mNum;
    if (ref && ref->have && ref->heap_n == m.mNum) {
        for (i = 0; i < m.mNum; i++) {
            double dx = m.aX[i] - ref->hx[i], dy = m.aY[i] - ref->hy[i], dz = m.aZ[i] - ref->hz[i];
            sum += dx * dx + dy * dy + dz * dz;
        }
        o->err[1] = sqrt(sum / m.mNum) / meanR;
    } else o->err[1] = NAN;
    if (keep) { /* this is the reference run */
        out->heap_n = m.mNum;
        out->hx = (double *)malloc(sizeof(double) * 3 * (size_t)m.mNum);
        out->hy = out->hx + m.mNum; out->hz = out->hy + m.mNum;
        for (i = 0; i < m.mNum; i++) { out->hx[i] = m.aX[i]; out->hy[i] = m.aY[i]; out->hz[i] = m.aZ[i]; }
    }
    md_model_free(&m);
}

/* ---------------------------------------------------------------------------
   (d) uniaxial compression of a bonded FCC block between walls
   --------------------------------------------------------------------------- */
#define UNI_NX 3
#define UNI_STRAIN 2e-4

static void scene_uniaxial(double factor, run_out *o, const refs *ref, double *E_out)
{
    md_model m;
    md_energies e;
    const double a = sqrt(2.0) * 0.01, R = 0.005;
    const double area = UNI_NX * a * UNI_NX * a, H = (UNI_NX - 0.5) * a + 4 * R; /* wall centre to wall centre */
    int nt, i, *top, samples = 0;
    int64_t s, n, every;
    double t_load, v, t0, z_top0, sx = 0, sy = 0, sxx = 0, sxy = 0, disp = 0, E;
    md_real *fx, *fy, *fz, *dx, *dy, *dz;
    md_result rc = MD_OK;
    new_model(&m, 0);
    nt = fcc_block(&m, UNI_NX, 1);
    md_connect_all(&m, 5e-7); /* the block and its two wall layers, bonded */
    md_set_damping(&m, 0.05);
    m.dT = factor * t50(&m);
    /* load over 2500 standard steps: some 10 periods of the block's
       fundamental mode, quasi-static with 5 % damping */
    t_load = (g_quick ? 1500 : 2500) * t50(&m);
    n = (int64_t)(t_load / m.dT + 0.5);
    v = UNI_STRAIN * H / (n * m.dT);
    every = n / 200 > 0 ? n / 200 : 1;
    top = (int *)malloc(sizeof(int) * nt);
    fx = (md_real *)malloc(sizeof(md_real) * (3 * (size_t)m.aNum + 3 * (size_t)nt));
    fy = fx + m.aNum; fz = fy + m.aNum; dx = fz + m.aNum; dy = dx + nt; dz = dy + nt;
    for (i = 0; i < nt; i++) { top[i] = m.aNum - 1 - nt + i; dx[i] = dy[i] = 0; dz[i] = (md_real)(-v * m.dT); }
    z_top0 = m.aZ[top[0]];
    md_set_nearby_ball(&m);
    md_energy_reset(&m);
    o->elements = m.mNum;
    o->seconds = 0;
    for (s = 0; s < n; s++) {
        t0 = now();
        md_move_elements(&m, nt, top, dx, dy, dz);
        rc = md_step(&m, 1);
        o->seconds += now() - t0;
        if (rc != MD_OK) break;
        disp += v * m.dT;
        if ((s + 1) % every == 0 && s + 1 > n / 2) {
            /* stress on the top wall (the model pushes it up), tension positive */
            double F = 0, sig, eps = disp / H;
            md_element_contact_force(&m, fx, fy, fz);
            for (i = 0; i < nt; i++) F += fz[top[i]];
            sig = F / area;
            sx += eps; sy += sig; sxx += eps * eps; sxy += eps * sig; samples++;
        }
    }
    o->steps = s;
    o->el_steps = (double)s * m.mNum;
    if (rc != MD_OK) refused(o, &m, rc);
    else {
        md_energy(&m, &e);
        E = (samples * sxy - sx * sy) / (samples * sxx - sx * sx);
        if (E_out) *E_out = E;
        o->rc = MD_OK;
        o->err[0] = ref && ref->have ? fabs(E - ref->uni_E) / ref->uni_E : NAN;
        o->err[1] = e.budget_relative;
        /* float positions: a move below half an ulp of z is rounded away */
        if (fabs((z_top0 - m.aZ[top[0]]) / disp - 1) > 0.01) {
            o->rc = MD_ERR_STATE;
            snprintf(o->why, sizeof o->why, "top wall moved %.3g of the commanded %.3g m (per-step move %.2g m "
                     "vs position rounding)", z_top0 - m.aZ[top[0]], disp, v * m.dT);
        }
    }
    free(top); free(fx);
    md_model_free(&m);
}

/* ---------------------------------------------------------------------------
   The references: 1/8 dT in double, computed here or read from a file
   --------------------------------------------------------------------------- */
static void ref_path(char *p, size_t n) { snprintf(p, n, "%s/reference.txt", g_out); }

static int read_refs(refs *r)
{
    char p[300];
    FILE *f;
    int i, ok = 1, q = -1;
    ref_path(p, sizeof p);
    if (!(f = fopen(p, "r"))) return 0;
    if (fscanf(f, "quick %d\nuniaxial_E %lf\nheap %d\n", &q, &r->uni_E, &r->heap_n) != 3 || q != g_quick ||
        r->heap_n <= 0 || r->heap_n > 100000) {
        fclose(f);
        return 0;
    }
    r->hx = (double *)malloc(sizeof(double) * 3 * (size_t)r->heap_n);
    r->hy = r->hx + r->heap_n; r->hz = r->hy + r->heap_n;
    for (i = 0; i < r->heap_n && ok; i++) ok = fscanf(f, "%lf %lf %lf", &r->hx[i], &r->hy[i], &r->hz[i]) == 3;
    fclose(f);
    if (!ok) { free(r->hx); r->hx = NULL; return 0; }
    r->have = r->from_file = 1;
    return 1;
}

static void make_refs(refs *r, int write)
{
    run_out o;
    char p[300];
    FILE *f;
    int i;
    memset(&o, 0, sizeof o);
    scene_heap(0.125, &o, NULL, 1, r);
    scene_uniaxial(0.125, &o, NULL, &r->uni_E);
    r->have = 1;
    if (!write) return;
    ref_path(p, sizeof p);
    if (!(f = fopen(p, "w"))) { fprintf(stderr, "sweep: cannot write %s\n", p); return; }
    fprintf(f, "quick %d\nuniaxial_E %.17g\nheap %d\n", g_quick, r->uni_E, r->heap_n);
    for (i = 0; i < r->heap_n; i++) fprintf(f, "%.17g %.17g %.17g\n", r->hx[i], r->hy[i], r->hz[i]);
    fclose(f);
}

/* ---------------------------------------------------------------------------
   The sweep table
   --------------------------------------------------------------------------- */
enum { SC_IMPACT, SC_ENERGY, SC_HEAP, SC_UNIAXIAL, N_SCENES };
static const char *g_scene[N_SCENES] = {"impact", "energy", "heap", "uniaxial"};
static const char *g_e1[N_SCENES] = {"duration_rel", "energy_max_rel", "budget_rel", "E_rel_vs_dt/8"};
static const char *g_e2[N_SCENES] = {"|e-1|", "drift_last/first", "rms_dx/R_vs_dt/8", "budget_rel"};

typedef struct row {
    int scene;
    double factor, dt, rate;   /* rate: element-steps/s, median */
    int elements;
    int64_t steps;
    double err[2];
    md_result rc;
    char why[256];
} row;

static void run_scene(int sc, double factor, run_out *o, const refs *ref)
{
    memset(o, 0, sizeof *o);
    switch (sc) {
    case SC_IMPACT: scene_impact(factor, o); break;
    case SC_ENERGY: scene_energy(factor, o); break;
    case SC_HEAP: scene_heap(factor, o, ref, 0, NULL); break;
    default: scene_uniaxial(factor, o, ref, NULL); break;
    }
}

static void print_rows(const row *rows, int n, FILE *f, int csv)
{
    int k;
    if (csv) fprintf(f, "scene,real,dt_factor,dt_s,elements,steps,element_steps_per_s,element_std_steps_per_s,error1_name,error1,error2_name,error2,status\n");
    else {
        fprintf(f, "%-9s %-6s %6s %10s %5s %8s %11s %11s  %-17s %9s  %-17s %9s  %s\n", "scene", "real", "dt/std", "dt (s)",
                "elem", "steps", "el-steps/s", "el-std/s", "error 1", "", "error 2", "", "status");
    }
    for (k = 0; k < n; k++) {
        const row *r = rows + k;
        if (csv)
            fprintf(f, "%s,%s,%g,%.6e,%d,%lld,%.4e,%.4e,%s,%.4e,%s,%.4e,\"%s\"\n", g_scene[r->scene], REAL_NAME, r->factor,
                    r->dt, r->elements, (long long)r->steps, r->rate, r->rate * r->factor, g_e1[r->scene], r->err[0], g_e2[r->scene],
                    r->err[1], r->rc == MD_OK ? "ok" : r->why);
        else
            fprintf(f, "%-9s %-6s %6g %10.3e %5d %8lld %11.3e %11.3e  %-17s %9.2e  %-17s %9.2e  %.90s\n", g_scene[r->scene],
                    REAL_NAME, r->factor, r->dt, r->elements, (long long)r->steps, r->rate, r->rate * r->factor, g_e1[r->scene], r->err[0],
                    g_e2[r->scene], r->err[1], r->rc == MD_OK ? "ok" : r->why);
    }
}

/* ---------------------------------------------------------------------------
   Pay only for what is used: the bench block scene, one change at a time
   --------------------------------------------------------------------------- */
enum { PAY_DEFAULT, PAY_SHEAR_OFF, PAY_NO_ENERGY, PAY_DAMPING, PAY_BONDS, PAY_NO_WATCHDOG, N_PAY };
static const char *g_pay[N_PAY] = {"default", "shear off", "no energy tracking", "damping 0.05",
                                   "bonds (connect_all)", "watchdog off"};

#include "block_scene.h"

/* bytes held by the model's arrays (element, active, slot tables at their
   allocated capacity, plus the row scratch; the cell grid lives only during
   a rebuild). Uses the
   header's own field tables, so an array added there is counted here. */
static double model_bytes(md_model *m)
{
    md__field f[MD__MAX_FIELDS];
    double b = 0;
    int n, k;
    n = md__a_fields(m, f);
    for (k = 0; k < n; k++) if (md__fget(f[k])) b += (double)f[k].size * m->in->capA;
    n = md__m_fields(m, f);
    for (k = 0; k < n; k++) if (md__fget(f[k])) b += (double)f[k].size * m->in->capM;
    n = md__slot_fields(m, f, 0);
    for (k = 0; k < n; k++) b += (double)f[k].size * m->in->capM * m->nCol;
    b += (double)m->in->capScratch;
    return b;
}

static void pay_table(int repeat, FILE *csv)
{
    const int NX = g_quick ? 8 : 10, steps = g_quick ? 150 : 300;
    double sec[N_PAY][16], bytes[N_PAY], rate[N_PAY];
    int v, r, elements = 0;
    char why[N_PAY][256];
    memset(why, 0, sizeof why);
    /* interleaved: every variant once per round, so load changes hit all alike */
    for (r = 0; r < repeat; r++)
        for (v = 0; v < N_PAY; v++) {
            md_model m;
            md_result rc;
            double t0;
            if (build_block(&m, NX, v != PAY_SHEAR_OFF, v != PAY_NO_ENERGY)) {
                fprintf(stderr, "sweep: block: %s\n", m.error);
                exit(1);
            }
            if (v == PAY_DAMPING) md_set_damping(&m, 0.05);
            if (v == PAY_BONDS) md_connect_all(&m, 5e-7);
            if (v == PAY_NO_WATCHDOG) m.watchdog = 0;
            elements = m.mNum;
            t0 = now();
            rc = md_step(&m, steps);
            sec[v][r] = now() - t0;
            if (rc != MD_OK) snprintf(why[v], sizeof why[v], "%s", m.error);
            bytes[v] = model_bytes(&m);
            md_model_free(&m);
        }
    for (v = 0; v < N_PAY; v++) rate[v] = (double)elements * steps / median(sec[v], repeat);
    printf("\npay only for what is used: bench block, %d elements, %d steps, dt 1e-5 s, %s, median of %d\n",
           elements, steps, REAL_NAME, repeat);
    printf("%-20s %12s %8s %12s %8s %9s\n", "variant", "el-steps/s", "x dflt", "model MiB", "x dflt", "B/elem");
    if (csv) fprintf(csv, "variant,real,elements,steps,element_steps_per_s,speed_ratio,model_bytes,memory_ratio,status\n");
    for (v = 0; v < N_PAY; v++) {
        printf("%-20s %12.3e %8.2f %12.2f %8.2f %9.0f %s\n", g_pay[v], rate[v], rate[v] / rate[0], bytes[v] / 1048576.0,
               bytes[v] / bytes[0], bytes[v] / elements, why[v]);
        if (csv)
            fprintf(csv, "%s,%s,%d,%d,%.4e,%.4f,%.0f,%.4f,\"%s\"\n", g_pay[v], REAL_NAME, elements, steps, rate[v],
                    rate[v] / rate[0], bytes[v], bytes[v] / bytes[0], why[v][0] ? why[v] : "ok");
    }
}

/* ---------------------------------------------------------------------------
   --plot: merge both CSVs, draw log10(error 1) against log10(speed)
   --------------------------------------------------------------------------- */
static int plot(void)
{
    static const char *reals[2] = {"double", "float"};
    double X[96], Y[N_SCENES * 2][96];
    const double *ys[N_SCENES * 2];
    char names[N_SCENES * 2][48];
    const char *np[N_SCENES * 2];
    char path[300], line[512];
    int rr, sc, np_ = 0, c, k, last_c = -1;
    FILE *all, *f;
    md_image img = {0, 0, NULL};
    snprintf(path, sizeof path, "%s/sweep.csv", g_out);
    if (!(all = fopen(path, "w"))) { fprintf(stderr, "sweep: cannot write %s\n", path); return 1; }
    for (c = 0; c < N_SCENES * 2; c++)
        for (k = 0; k < (int)(sizeof X / sizeof X[0]); k++) Y[c][k] = NAN;
    /* one block of points per curve, a NaN between blocks: md_plot_curves
       joins only neighbouring finite points, so curves sharing one x array
       stay apart */
    for (rr = 0; rr < 2; rr++) {
        snprintf(path, sizeof path, "%s/sweep_%s.csv", g_out, reals[rr]);
        if (!(f = fopen(path, "r"))) { fprintf(stderr, "sweep: %s missing (run build/sweep and build/sweep_float)\n", path); fclose(all); return 1; }
        for (k = 0; fgets(line, sizeof line, f); k++) {
            char sname[32], rname[16];
            double fac, dt, rate, srate, e1;
            int el;
            long long st;
            if (k == 0) { if (rr == 0) fputs(line, all); continue; }
            fputs(line, all);
            if (sscanf(line, "%31[^,],%15[^,],%lf,%lf,%d,%lld,%lf,%lf,%*[^,],%lf", sname, rname, &fac, &dt, &el, &st, &rate,
                       &srate, &e1) != 9)
                continue;
            for (sc = 0; sc < N_SCENES; sc++) if (!strcmp(sname, g_scene[sc])) break;
            if (sc == N_SCENES || np_ + 2 > (int)(sizeof X / sizeof X[0])) continue;
            c = sc * 2 + rr;
            if (np_ > 0 && c != last_c) X[np_++] = NAN; /* a new curve starts */
            last_c = c;
            X[np_] = log10(srate);
            Y[c][np_] = isfinite(e1) ? log10(e1 > 1e-16 ? e1 : 1e-16) : NAN;
            np_++;
        }
        fclose(f);
    }
    fclose(all);
    for (c = 0; c < N_SCENES * 2; c++) {
        snprintf(names[c], sizeof names[c], "%s %s: %s", g_scene[c / 2], reals[c % 2], g_e1[c / 2]);
        np[c] = names[c];
        ys[c] = Y[c];
    }
    if (md_plot_curves(&img, 1000, 720, "error against speed, dt = 1/4 .. 4 x standard (log10 both)",
                       "log10 simulated time per wall second, in element x standard steps (el-steps/s x dt/std)",
                       "log10 error 1 (see legend)",
                       np_, X, N_SCENES * 2, ys, np) != MD_OK) {
        fprintf(stderr, "sweep: plot failed\n");
        return 1;
    }
    snprintf(path, sizeof path, "%s/error_vs_speed.png", g_out);
    if (md_image_write_png(&img, path) != MD_OK) { fprintf(stderr, "sweep: cannot write %s\n", path); return 1; }
    md_image_free(&img);
    printf("wrote %s/sweep.csv and %s\n", g_out, path);
    return 0;
}

/* ---------------------------------------------------------------------------
   main
   --------------------------------------------------------------------------- */
int main(int argc, char **argv)
{
    int repeat = 3, csv = 0, pay = 1, do_plot = 0, a, sc, fi, r, n = 0;
    row rows[N_SCENES * N_FACTORS];
    double sec[N_SCENES * N_FACTORS][16], t_start = now();
    refs ref;
    char path[300];
    FILE *f;
    for (a = 1; a < argc; a++) {
        if (!strcmp(argv[a], "--quick")) g_quick = 1;
        else if (!strcmp(argv[a], "--repeat") && a + 1 < argc) repeat = atoi(argv[++a]);
        else if (!strcmp(argv[a], "--csv")) csv = 1;
        else if (!strcmp(argv[a], "--no-pay")) pay = 0;
        else if (!strcmp(argv[a], "--plot")) do_plot = 1;
        else if (!strcmp(argv[a], "--out") && a + 1 < argc) snprintf(g_out, sizeof g_out, "%s", argv[++a]);
        else {
            fprintf(stderr, "usage: sweep [--quick] [--repeat K] [--csv] [--no-pay] [--out DIR] | sweep --plot [--out DIR]\n");
            return 2;
        }
    }
    if (repeat < 1) repeat = 1;
    if (repeat > 16) repeat = 16;
#ifdef _OPENMP
    omp_set_num_threads(1);
#endif
    {   /* mkdir -p out/sweep */
        char p[256];
        size_t k;
        snprintf(p, sizeof p, "%s", g_out);
        for (k = 1; p[k]; k++)
            if (p[k] == '/') { p[k] = 0; mkdir(p, 0777); p[k] = '/'; }
        mkdir(p, 0777);
    }
    if (do_plot) return plot();

    /* references: the double build computes and writes them, the float build
       reads them (or, without the file, computes its own in float and says so) */
    memset(&ref, 0, sizeof ref);
    if (sizeof(md_real) == sizeof(double)) make_refs(&ref, 1);
    else if (!read_refs(&ref)) {
        fprintf(stderr, "sweep: no %s/reference.txt for this mode (run build/sweep first): references "
                "from a FLOAT run at dT/8\n", g_out);
        make_refs(&ref, 0);
    }

    /* the sweep, interleaved: every (scene, factor) once per round */
    for (r = 0; r < repeat; r++)
        for (sc = 0, n = 0; sc < N_SCENES; sc++)
            for (fi = 0; fi < N_FACTORS; fi++, n++) {
                run_out o;
                run_scene(sc, g_factors[fi], &o, &ref);
                sec[n][r] = o.seconds;
                if (r == 0) {
                    row *w = rows + n;
                    w->scene = sc; w->factor = g_factors[fi];
                    w->elements = o.elements; w->steps = o.steps;
                    w->err[0] = o.err[0]; w->err[1] = o.err[1];
                    w->rc = o.rc;
                    snprintf(w->why, sizeof w->why, "%s", o.why);
                }
                rows[n].rate = o.el_steps; /* element-steps, divided below */
            }
    for (n = 0; n < N_SCENES * N_FACTORS; n++) {
        double t = median(sec[n], repeat);
        rows[n].rate = t > 0 && rows[n].steps > 0 ? rows[n].rate / t : NAN;
    }
    /* the dT of each row: factor x the unrounded standard step of its scene */
    for (sc = 0; sc < N_SCENES; sc++) {
        md_model m;
        double base;
        if (sc == SC_IMPACT) {
            double x[2] = {-0.005, 0.005}, y[2] = {0, 0}, z[2] = {0, 0}, rr[2] = {0.005, 0.005};
            new_model(&m, 0);
            add(&m, 2, x, y, z, rr, MD_MODEL);
        } else if (sc == SC_HEAP) build_heap(&m);
        else { new_model(&m, 0); fcc_block(&m, 1, 0); }
        base = t50(&m);
        md_model_free(&m);
        for (fi = 0; fi < N_FACTORS; fi++) rows[sc * N_FACTORS + fi].dt = g_factors[fi] * base;
    }

    printf("speed against error, %s, median of %d interleaved runs%s%s\n", REAL_NAME, repeat, g_quick ? ", quick" : "",
           ref.from_file ? ", references from the double run" : "");
    print_rows(rows, N_SCENES * N_FACTORS, stdout, 0);
    printf("uniaxial reference (dT/8, %s): E = %.4g Pa along [100] (material input E 1e9 Pa, rated 2.7e9)\n",
           ref.from_file || sizeof(md_real) == sizeof(double) ? "double" : "float", ref.uni_E);
    if (csv) print_rows(rows, N_SCENES * N_FACTORS, stdout, 1);
    snprintf(path, sizeof path, "%s/sweep_%s.csv", g_out, REAL_NAME);
    if ((f = fopen(path, "w"))) { print_rows(rows, N_SCENES * N_FACTORS, f, 1); fclose(f); }
    if (pay) {
        snprintf(path, sizeof path, "%s/pay_%s.csv", g_out, REAL_NAME);
        f = fopen(path, "w");
        pay_table(repeat, f);
        if (f) fclose(f);
    }
    printf("(%.0f s)\n", now() - t_start);
    if (ref.hx) free(ref.hx);
    return 0;
}
