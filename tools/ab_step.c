/* tools/ab_step.c - one timing of md_step for tools/ab_header.sh: the block
   scene (4 NX^3 spheres, tools/block_scene.h) or the same block bonded,
   stepped STEPS times after one warm-up step. It uses only calls every
   version of the header has, so the script can build it against an older
   matdem.h and compare. Prints element-steps per second by wall clock and
   by process CPU time.

       ab_step block|bonded NX STEPS */
#define _POSIX_C_SOURCE 200809L /* clock_gettime under -std=c99 */
#define MATDEM_IMPLEMENTATION
#include "matdem.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "block_scene.h"

static double seconds(clockid_t c)
{
    struct timespec s;
    clock_gettime(c, &s);
    return (double)s.tv_sec + 1e-9 * (double)s.tv_nsec;
}

int main(int argc, char **argv)
{
    md_model m;
    int nx, steps;
    double w0, c0, w, c;
    if (argc != 4 || (strcmp(argv[1], "block") && strcmp(argv[1], "bonded"))) {
        fprintf(stderr, "usage: ab_step block|bonded NX STEPS\n");
        return 2;
    }
    nx = atoi(argv[2]);
    steps = atoi(argv[3]);
    if (nx < 1 || steps < 1) return 2;
    if (!strcmp(argv[1], "bonded") ? build_bonded(&m, nx) : build_block(&m, nx, 1, 1)) return 1;
    if (md_step(&m, 1) != MD_OK) return 1;
    w0 = seconds(CLOCK_MONOTONIC);
    c0 = seconds(CLOCK_PROCESS_CPUTIME_ID);
    if (md_step(&m, steps) != MD_OK) { fprintf(stderr, "%s\n", m.error); return 1; }
    w = seconds(CLOCK_MONOTONIC) - w0;
    c = seconds(CLOCK_PROCESS_CPUTIME_ID) - c0;
    printf("%.4e %.4e\n", (double)m.mNum * steps / w, (double)m.mNum * steps / c);
    md_model_free(&m);
    return 0;
}
