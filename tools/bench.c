/* tools/bench: element-steps per second and peak memory of named scenes.
   Scenes:
     block   the shared FCC block on a floor (../shared/bench/README.md): 4 NX^3
             spheres d = 0.01 m, rho 2650, pair kn = ks = 2e5 N/m (element 4e5),
             friction 0.5, no bonds, no damping, g = 9.81, dt = 1e-5. The floor
             is one wall element under each bottom-layer sphere (radius 0.005,
             centre z = -0.01), so every bottom sphere touches the plane
             z = -0.005 as in the peers' wall/gran zplane.
     bonded  the block bonded (md_connect_all), the top layer pressed with a
             platen body force of 1e3 x its weight (tools/block_scene.h)
     pile    a random polydisperse pile (radius ratio 2.3) falling onto the
             floor with damping and friction, about 4 NX^3 elements
   Usage: bench [--scene block|bonded|pile] [--nx 20] [--threads 1] [--steps 1000]
                [--repeat 3] [--csv] [--law linear|hertz|user]
   --law picks the normal contact law: the built-in linear one (default),
   Hertz, or the linear law written as a user callback (the cost of the
   callback interface itself).
   The figure is the median over --repeat runs of the stepping loop only
   (setup excluded). Peak memory is the process's peak resident set. */
#define MATDEM_IMPLEMENTATION
#include "matdem.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <time.h>
#ifdef _OPENMP
#include <omp.h>
#endif

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

static long peak_rss_bytes(void)
{
    struct rusage u;
    getrusage(RUSAGE_SELF, &u);
    return u.ru_maxrss * 1024L;
}

#include "block_scene.h"

/* the linear law as a user callback (--law user) */
static void linear_fn(void *user, const md_contact_slots *in, md_real *Fn)
{
    int k;
    (void)user;
    for (k = 0; k < in->n; k++) Fn[k] = in->Kn[k] * in->Xn[k];
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

int main(int argc, char **argv)
{
    const char *scene = "block", *law = "linear";
    int nx = 20, threads = 1, repeat = 3, csv = 0, a, r;
    long steps = 1000;
    double sec[32];
    for (a = 1; a < argc; a++) {
        if (!strcmp(argv[a], "--scene") && a + 1 < argc) scene = argv[++a];
        else if (!strcmp(argv[a], "--nx") && a + 1 < argc) nx = atoi(argv[++a]);
        else if (!strcmp(argv[a], "--threads") && a + 1 < argc) threads = atoi(argv[++a]);
        else if (!strcmp(argv[a], "--steps") && a + 1 < argc) steps = atol(argv[++a]);
        else if (!strcmp(argv[a], "--repeat") && a + 1 < argc) repeat = atoi(argv[++a]);
        else if (!strcmp(argv[a], "--csv")) csv = 1;
        else if (!strcmp(argv[a], "--law") && a + 1 < argc) law = argv[++a];
        else { fprintf(stderr, "usage: bench [--scene block|bonded|pile] [--nx N] [--threads T] [--steps S] [--repeat K] [--law linear|hertz|user] [--csv]\n"); return 2; }
    }
    if (repeat < 1) repeat = 1;
    if (repeat > 32) repeat = 32;
    if (strcmp(law, "linear") && strcmp(law, "hertz") && strcmp(law, "user")) {
        fprintf(stderr, "bench: unknown law '%s' (linear, hertz, user)\n", law);
        return 2;
    }
    if (strcmp(scene, "block") && strcmp(scene, "bonded") && strcmp(scene, "pile")) {
        fprintf(stderr, "bench: unknown scene '%s' (block, bonded, pile)\n", scene);
        return 2;
    }
#ifdef _OPENMP
    omp_set_num_threads(threads);
#else
    threads = 1;
#endif
    if (csv) printf("scene,elements,threads,steps,seconds,element_steps_per_s,peak_rss_bytes,model_bytes,law\n");
    {
        md_model m;
        double t, med;
        for (r = 0; r < repeat; r++) {
            if (!strcmp(scene, "block") ? build_block(&m, nx, 1, 1)
                : !strcmp(scene, "bonded") ? build_bonded(&m, nx) : build_pile(&m, nx)) { fprintf(stderr, "bench: could not build the scene: %s\n", m.error); return 1; }
            if (!strcmp(law, "hertz")) md_set_contact_law(&m, MD_LAW_HERTZ, NULL, NULL);
            if (!strcmp(law, "user")) md_set_contact_law(&m, MD_LAW_USER, linear_fn, NULL);
            t = now();
            if (md_step(&m, steps) != MD_OK) { fprintf(stderr, "bench: %s\n", m.error); return 1; }
            sec[r] = now() - t;
            if (r == repeat - 1) {
                qsort(sec, (size_t)repeat, sizeof sec[0], cmp_double);
                med = sec[repeat / 2];
                if (csv)
                    printf("%s,%d,%d,%ld,%.4f,%.4e,%ld,%lu,%s\n", scene, m.mNum, threads, steps, med,
                           (double)m.mNum * steps / med, peak_rss_bytes(), (unsigned long)md_memory_bytes(&m), law);
                else
                    printf("%-6s elements %d threads %d steps %ld: %.3f s, %.3e element-steps/s, "
                           "peak RSS %.1f MiB (%.0f B/element), model %.0f B/element, row width %d, rebuilds %d, "
                           "law %s\n",
                           scene, m.mNum, threads, steps, med, (double)m.mNum * steps / med,
                           peak_rss_bytes() / 1048576.0, (double)peak_rss_bytes() / m.mNum,
                           (double)md_memory_bytes(&m) / m.mNum, m.nCol, m.nRebuild, law);
            }
            md_model_free(&m);
        }
    }
    return 0;
}
