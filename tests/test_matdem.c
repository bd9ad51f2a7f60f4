/* The one test program of matdem.h. Each area's tests live in tests/t_*.c,
   included here; every check names the law it tests and why its tolerance.
   Closing line: "N passed, N failed"; exit status 1 on any failure. */
#define MATDEM_IMPLEMENTATION
#include "matdem.h"
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#ifdef _OPENMP
#include <omp.h>
#endif

static int g_pass, g_fail;
static const char *g_test = "";

#define TEST(name) (g_test = (name), printf("  %s\n", g_test))
#define CHECK(cond, ...)                                                      \
    do {                                                                      \
        if (cond) g_pass++;                                                   \
        else {                                                                \
            g_fail++;                                                         \
            printf("FAIL %s:%d [%s]: ", __FILE__, __LINE__, g_test);          \
            printf(__VA_ARGS__);                                              \
            printf("\n");                                                     \
        }                                                                     \
    } while (0)
/* |a - b| <= tol * |b| */
#define CHECK_REL(a, b, tol, what)                                            \
    CHECK(fabs((double)(a) - (double)(b)) <= (tol) * fabs((double)(b)),       \
          "%s: got %.10g, expected %.10g (rel tol %g)", what, (double)(a), (double)(b), (double)(tol))

#include "t_core.c"
#include "t_files.c"
#include "t_stability.c"
#include "t_groups.c"
#include "t_sweep.c"
#include "t_kernel.c"
#include "t_contacts.c"
#include "t_hostile.c"
#include "t_golden.c"
#include "t_hard.c"
#include "t_pending.c"

int main(void)
{
    printf("matdem.h %s tests\n", MATDEM_VERSION_STRING);
    run_core_tests();
    run_files_tests();
    run_stability_tests();
    run_groups_tests();
    run_sweep_tests();
    run_kernel_tests();
    run_contacts_tests();
    run_hostile_tests();
    run_golden_tests();
    run_hard_tests();
    run_pending_tests();
    printf("%d passed, %d failed\n", g_pass, g_fail);
    return g_fail ? 1 : 0;
}
