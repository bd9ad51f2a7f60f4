/* matdem.h 0.1.0 - matrix-style discrete element method (DEM) for rock and soil
   in one C99/C++ header. MIT licence, see the end of this file.

   ============================================================================
   MANUAL
   ============================================================================

   What it is
     A re-creation of MatDEM's data model and physics (bonded elastic spheres,
     neighbour matrix, velocity Verlet, energy bookkeeping) as a single header
     that drops into any C or C++ program. Element arrays keep MatDEM's names
     (aX, aR, mVX, nBall, bFilter ...), so a MatDEM script maps onto the code.

   Build
     In exactly one .c/.cpp file:
         #define MATDEM_IMPLEMENTATION
         #include "matdem.h"
     Everywhere else just #include "matdem.h". Compile with -fopenmp to run the
     row loops on several threads; the results are the same bits either way.

   Configuration macros (define before the include that has MATDEM_IMPLEMENTATION)
     MATDEM_REAL        floating type of all physics arrays (default double)
     MATDEM_STATIC      make every function static to the including file
     MD_MALLOC/MD_REALLOC/MD_FREE   the allocator (define all three or none)
     MATDEM_REFERENCE_KERNEL   use the plain reference contact kernel

   Compiler flags and speed
     The library is correct with any flags (contraction to FMA is switched off
     inside it, so results do not depend on -ffp-contract). The speed figures
     (tools/bench, tools/bench_vs_lammps.sh) are for
         -O3 -march=native -fno-math-errno -fno-trapping-math
     (-fno-math-errno lets sqrt inline; about 3% fewer instructions). Never
     -ffast-math: it reorders sums and breaks the same-bits guarantees.

   Kernels and threads
     The fast kernel computes each pair once, in the row of its lower id (a
     pair with a wall in the active's row). Rows run in ascending order in a
     fixed block per thread; the force on the higher element collects in its
     mAX..mAZ (used as a force sum inside md_step), which receives its slots
     in slot order, or, for rows next to another thread's block, goes to the
     mirror slot and is summed after a barrier. A finished row starts its
     next step at once. Mirror slots (nMirror says where) are all written
     before md_step returns, so between calls both rows hold each pair. The
     reference kernel (m->reference_kernel = 1) computes every slot of every
     row on its own. Both apply one law with the same operations, so they
     give the same bits; so do 1 and N threads, and rebuilding nBall every
     step (m->rebuild_every_step = 1) or only when needed (all tested in
     tests/t_kernel.c). Heats of a pair and the work of explicit moves on it
     are booked to the element that owns the pair: the lower id, or the
     active of a pair with a wall.

   Memory (tools/bench, block scene, row width 12): about 990 bytes per
     element for the model's own arrays (md_memory_bytes), of which 660 are
     the neighbour matrix; adding model elements before any wall copies
     nothing, later additions and model <-> wall changes copy the arrays once.

   Ten lines
         md_model m;  md_model_init(&m, NULL);            // defaults
         md_material rock;  md_material_init(&rock, "rock",
               3e9, 0.2, 1e6, 1e7, 0.6, 2600, 0.01);      // E nu Tu Cu mui rho d
         int mat;  md_add_material(&m, &rock, &mat);
         md_real x[2] = {0, 0.0099}, y[2] = {0, 0}, z[2] = {0, 0}, r[2] = {0.005, 0.005};
         md_obj o = {2, x, y, z, r, NULL};
         md_add_elements(&m, &o, mat, MD_MODEL, NULL);
         md_connect_all(&m, 0.0);                          // bond touching pairs
         md_set_standard_dt(&m);  md_step(&m, 1000);
         md_energies e;  md_energy(&m, &e);  md_model_free(&m);

   Units: SI throughout (m, kg, s, N, Pa, J). Any consistent set works.

   Numbering (MatDEM numbers from 1; matdem.h from 0)
     active ("model") elements   0 .. mNum-1     integrated, have a row in nBall
     wall ("fixed") elements     mNum .. aNum-2  move only when moved explicitly
     virtual element             aNum-1          pads nBall, exerts no force
     Turning actives into walls or back renumbers; every array, row, bond and
     list that holds ids is renumbered with it, and the call can return the
     old -> new map. Ids taken before such a call are stale.

   Signs: tension positive. Xn = L - (Ri + Rj) > 0 is a gap (or bond stretch);
     the normal force on the row element is the vector nFnX/nFnY/nFnZ, along
     n (pointing to the neighbour) in tension, against it in compression.
     Gravity acts along -Z.

   Errors: every call that can fail returns md_result (MD_OK = 0). On failure
     the model is unchanged and md_last_error(m) says what was wrong and where;
     an optional log callback (m->log) hears the same message. The library
     never prints, aborts or exits on its own.

   Decisions where MatDEM is silent ((open) in MODEL.md), each tested:
     - pair friction mu = min(aMUp_i, aMUp_j), like Fb and Fs0.
     - shear history: projected onto the current contact plane each step
       (Fs -= (Fs.n) n). The operation is symmetric in i and j, so rows i and j
       stay exact opposites; it loses |Fs| only to second order in the rotation.
     - standard dT = min element period / 50, rounded down to one significant
       digit (3.7e-5 -> 3e-5).
     - friction heat = work put into the shear spring minus its change of
       elastic energy, so the budget closes with sliding.
     - heat of a breaking bond = the energy it held at the start of the step,
       plus the work done on it during the step (trapezoid of its old force
       and the force it still transmits), less the energy it keeps; so the
       energy budget closes across cracks. A shear-broken bond in compression
       keeps the frictional part mu|Fn| of its shear force; the step of
       breaking counts no sliding.
     - the normal force is stored as the vector nFnX/nFnY/nFnZ, as in MatDEM;
       md_slot_force() gives normal + shear.
     - heats and move work of a pair are booked to its lower id (the active
       of a pair with a wall), so per-element accounts do not depend on the
       thread count; totals are what they would be split half and half.
     - element scaling with radius R (reference R0 = d/2 of the material):
       aKN, aKS ~ R; aFS0 ~ R^2; aBF and mass ~ R^3; mVis ~ R^2 (MODEL.md 7).
     - a bonded pair is never dropped by a neighbour rebuild; when it has left
       the search range the contact kernel breaks it (tensile crack).
     - element stress: sigma_i = (1/V_i) sum_j f_ij (x) (R_i n_ij), V_i the
       sphere volume, tension positive.
     - heat of element failure (MatDEM's fifth heat) is reported but is always
       zero: matdem.h has no element failure model yet.

   ============================================================================
   CONTENTS (the implementation follows the same order)
   ============================================================================
     1. Configuration and basic types
     2. Results and messages
     3. Materials: macro <-> micro parameters
     4. The model: arrays, description, life cycle
     5. Elements: adding, model <-> wall, fixed DOF, explicit moves
     6. Neighbour matrix: cell grid, rows, state kept across rebuilds
     7. Bonds and the crack log
     8. Contact law: linear elastic bonded (the row kernel)
     9. Stepping: damping, velocity Verlet, time step, balance
    10. Energy bookkeeping
    11. Read-back: slot forces, wall forces, element stress
*/
#ifndef MATDEM_H
#define MATDEM_H

#define MATDEM_VERSION_MAJOR 0
#define MATDEM_VERSION_MINOR 1
#define MATDEM_VERSION_PATCH 0
#define MATDEM_VERSION_STRING "0.1.0"

/* ==========================================================================
   1. Configuration and basic types
   ========================================================================== */
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#ifndef MATDEM_REAL
#define MATDEM_REAL double
#endif
typedef MATDEM_REAL md_real;

#ifdef MATDEM_STATIC
#define MD_API static
#elif defined(__cplusplus)
#define MD_API extern "C"
#else
#define MD_API extern
#endif

#if defined(__cplusplus)
#define MD_RESTRICT __restrict
#else
#define MD_RESTRICT restrict
#endif

/* element kinds for md_add_elements */
typedef enum md_kind { MD_MODEL = 0, MD_WALL = 1 } md_kind;

/* a free-standing set of elements (MatDEM's obj struct, group2Obj's output):
   n elements at x, y, z with radius r; groupId may be NULL (then 0). The
   arrays belong to whoever made the md_obj. */
typedef struct md_obj {
    int n;
    md_real *x, *y, *z, *r;
    int *groupId;
} md_obj;

/* ==========================================================================
   2. Results and messages
   ========================================================================== */
typedef enum md_result {
    MD_OK = 0,
    MD_ERR_ARG,       /* an argument is invalid (NULL, negative, out of range) */
    MD_ERR_NOMEM,     /* an allocation failed */
    MD_ERR_MATERIAL,  /* material parameters outside the model's validity */
    MD_ERR_STATE,     /* the call does not fit the model's present state */
    MD_ERR_UNSTABLE,  /* stepping stopped: the model is no longer physical */
    MD_ERR_IO,        /* a file could not be read or written */
    MD_ERR_FORMAT,    /* a file is damaged, truncated or not ours */
    MD_RESULT_COUNT
} md_result;

MD_API const char *md_result_string(md_result r);

/* log callback: level 0 = error, 1 = warning, 2 = info */
typedef void (*md_log_fn)(void *user, int level, const char *message);

/* ==========================================================================
   3. Materials: macro <-> micro parameters (MODEL.md 7)
   ========================================================================== */
/* rate[] indices, and MatDEM's default rates */
enum { MD_RATE_E, MD_RATE_NU, MD_RATE_TU, MD_RATE_CU, MD_RATE_MUI, MD_RATE_RHO };
#define MD_DEFAULT_RATES {2.7, 0.8, 6.0, 6.5, 1.0, 1.19}

typedef struct md_material {
    char name[32];
    /* macro properties (input) */
    double E;    /* Young's modulus, Pa */
    double nu;   /* Poisson ratio; after its rate it must be <= 0.2 */
    double Tu;   /* tensile strength, Pa */
    double Cu;   /* uniaxial compressive strength, Pa */
    double mui;  /* internal friction coefficient; after its rate >= 0.354 */
    double rho;  /* density, kg/m^3 */
    double d;    /* element diameter the micro values are for, m */
    double rate[6]; /* multipliers applied to E nu Tu Cu mui rho first */
    /* micro parameters of one element of diameter d (md_material_compute) */
    double kn, ks;   /* element normal / shear stiffness, N/m (pair: half) */
    double xb;       /* element breaking displacement, m */
    double fb;       /* element breaking force aBF = kn * xb, N */
    double fs0;      /* initial shear strength aFS0, N */
    double mup;      /* inter-element friction coefficient aMUp */
    double mass;     /* element mass, kg (close packing, rho d^3 / sqrt 2) */
} md_material;

/* pair-level micro values (MODEL.md 7 names) */
typedef struct md_micro {
    double Kn, Ks, Xb, Fb, Fs0, mup, Mp;
} md_micro;

/* Fill *mat from macro properties with the default rates and compute the micro
   values. Refuses (MD_ERR_MATERIAL, message) non-positive E, Tu, Cu, rho, d,
   nu*rate > 0.2 (Ks < 0) and mui*rate < 0.354 (mup < 0). */
MD_API md_result md_material_init(md_material *mat, const char *name, double E,
                                  double nu, double Tu, double Cu, double mui,
                                  double rho, double d);
/* recompute the micro values of *mat after changing its macro fields or rates */
MD_API md_result md_material_compute(md_material *mat);
/* the forward map on rated values, without a material: macro[6] = E nu Tu Cu
   mui rho (already multiplied by their rates), d the diameter */
MD_API md_result md_macro_to_micro(const double macro[6], double d, md_micro *out,
                                   char *why, size_t why_size);
/* the inverse map: the macro properties (E nu Tu Cu mui rho, as rated values)
   of a close-packed lattice with these pair values and diameter d */
MD_API void md_micro_to_macro(const md_micro *p, double d, double macro[6]);

/* ==========================================================================
   4. The model: arrays, description, life cycle
   ========================================================================== */
typedef struct md_model_desc {
    int dims;            /* 3, or 2: all Y = 0, no Y motion (default 3) */
    double gravity;      /* m/s^2 along -Z, applied as mGZ = -m g (default 9.8) */
    double damping_rate; /* vRate: fraction of critical damping per element
                            (default 0 = undamped; MatDEM: about 1/(elements
                            along Z) for quasi-static balancing) */
    double dSide_rate;   /* search margin dSide = rate * mean radius (0.4) */
    int shear;           /* 1: tangential springs (MatDEM isShear), 0: normal only */
    int track_energy;    /* 1: keep heats, work and gravity energy per element */
    md_log_fn log;       /* optional: hears every error message */
    void *log_user;
} md_model_desc;

MD_API md_model_desc md_default_model_desc(void);

/* one entry of the crack log */
enum { MD_CRACK_TENSILE = 1, MD_CRACK_SHEAR = 2 };
typedef struct md_crack {
    int i, j;          /* element ids (renumbered with the model; -1 deleted) */
    int type;          /* MD_CRACK_TENSILE or MD_CRACK_SHEAR */
    int64_t step;      /* step number when it broke */
    double x, y, z;    /* contact point at breaking */
} md_crack;

/* heats, in MatDEM's five kinds */
enum { MD_HEAT_VISCOUS, MD_HEAT_TENSILE, MD_HEAT_SHEAR, MD_HEAT_FRICTION,
       MD_HEAT_FAILURE, MD_HEAT_COUNT };

/* The model. Every array is readable; arrays marked (rw) may be written by
   the user between steps (positions through md_move_elements only, so that
   work and neighbour search stay right). Layout: structure of arrays. a*
   arrays have aNum entries (the virtual element last), m* arrays mNum, and
   per-slot arrays mNum * nCol entries, row i at [i * nCol, (i + 1) * nCol). */
typedef struct md_model {
    /* counts */
    int aNum;            /* all elements, virtual included */
    int mNum;            /* active elements */
    int nCol;            /* columns of nBall (row width) */
    int dims;
    /* element arrays, length aNum */
    md_real *aX, *aY, *aZ;      /* position, m */
    md_real *aR;                /* radius, m */
    md_real *aKN, *aKS;         /* element stiffness, N/m (rw) */
    md_real *aBF;               /* element breaking force, N (rw) */
    md_real *aFS0;              /* element initial shear strength, N (rw) */
    md_real *aMUp;              /* friction coefficient (rw) */
    int *aMatId;                /* material index */
    int *groupId;               /* MatDEM d.GROUP.groupId (rw) */
    md_real *aDX, *aDY, *aDZ;   /* displacement in the last step */
    md_real *aMX, *aMY, *aMZ;   /* explicit moves since the last force pass */
    md_real *aX0, *aY0, *aZ0;   /* positions at the last neighbour build */
    /* active-element arrays, length mNum */
    md_real *mM;                /* mass, kg (rw) */
    md_real *mVis;              /* viscous damping coefficient, N s/m (rw) */
    md_real *mVX, *mVY, *mVZ;   /* velocity, m/s (rw) */
    md_real *mAX, *mAY, *mAZ;   /* acceleration of the last step, m/s^2 */
    md_real *mVFX, *mVFY, *mVFZ;/* damping force of the last step, N (NULL
                                   until a step runs with damping) */
    md_real *mGX, *mGY, *mGZ;   /* body force, N (mGZ = -m g) (rw) */
    unsigned char *mFix;        /* fixed DOF bits: 1 X, 2 Y, 4 Z (FixXId..) */
    /* energy accumulators per active element (track_energy), J */
    md_real *mHeat[MD_HEAT_COUNT];
    md_real *mWork;             /* work done on it by explicit moves */
    md_real *mEgrav;            /* change of gravity energy since reset */
    /* neighbour matrix and per-slot arrays, mNum x nCol */
    int *nBall;                 /* neighbour ids ascending, padded with aNum-1 */
    unsigned char *cFilter;     /* 1: in compression */
    unsigned char *tFilter;     /* 1: bonded and in tension */
    unsigned char *bFilter;     /* 1: bonded (NULL until something bonds) */
    unsigned char *nBreak;      /* internal: crack type on the breaking step */
    md_real *nBondRate;         /* strength multiplier (NULL with bFilter) */
    md_real *nFnX, *nFnY, *nFnZ;/* normal force on the row element, N */
    md_real *nFsX, *nFsY, *nFsZ;/* shear force on the row element (history) */
    md_real *nClump;            /* initial overlap of clump pairs (NULL) */
    unsigned char *nMirror;     /* slot of the row element in the neighbour's
                                   row (actives only; NULL if nCol > 255);
                                   derived, refreshed by every rebuild */
    /* settings */
    double dT;                  /* time step, s (rw) */
    double dSide;               /* neighbour search margin, m (rw; md_add_elements
                                   sets it to dSide_rate * mean radius) */
    double dSide_rate;
    double gravity;             /* g used for new elements, m/s^2 */
    double damping_rate;        /* vRate used for new elements */
    int shear;                  /* tangential springs on */
    int track_energy;
    int rebuild_every_step;     /* 1: rebuild nBall every step (testing) */
    int reference_kernel;       /* 1: step with the plain reference kernel
                                   (default 0, or 1 with MATDEM_REFERENCE_KERNEL) */
    /* time */
    int64_t step;               /* steps taken */
    double time;                /* simulated time, s */
    /* materials */
    md_material *Mats;
    int nMat;
    /* crack log */
    md_crack *cracks;
    int64_t nCrack, capCrack;
    /* energy reference (md_energy_reset) */
    double energy0;             /* mechanical energy at reset, J */
    /* messages */
    md_log_fn log;
    void *log_user;
    char error[256];
    /* internal (md__): capacities, grid, scratch */
    int capA, capM, capCol;
    int needRebuild, anyMoved, nRebuild;
    int *gridStart, *gridIds, *gridCell;
    int gridN[3];
    size_t capGrid, capGridE;
    double gridOrigin[3], gridH;
    unsigned char *rowScratch;
    size_t capScratch;
    unsigned char *rowEvent;
} md_model;

/* desc may be NULL for md_default_model_desc() */
MD_API md_result md_model_init(md_model *m, const md_model_desc *desc);
MD_API void md_model_free(md_model *m);
MD_API const char *md_last_error(const md_model *m);
/* bytes the model holds in its own allocations: every array at its allocated
   capacity, grid, scratch, materials and crack log (not the md_model itself) */
MD_API size_t md_memory_bytes(const md_model *m);

/* materials table: the model keeps a copy; *id gets its index */
MD_API md_result md_add_material(md_model *m, const md_material *mat, int *id);

/* ==========================================================================
   5. Elements: adding, model <-> wall, fixed DOF, explicit moves
   ========================================================================== */
/* Add obj->n elements with material mat_id (micro values scaled by radius).
   MD_MODEL elements get ids mNum.. (walls shift up by n, renumbered
   everywhere); MD_WALL elements are appended after the walls. *first_id (may
   be NULL) gets the first new id. In a 2D model every y must be 0. */
MD_API md_result md_add_elements(md_model *m, const md_obj *obj, int mat_id,
                                 md_kind kind, int *first_id);
/* MatDEM d.defineWallElement / d.defineModelElement: turn the listed elements
   into walls (or actives). old2new (may be NULL) gets aNum entries: the new id
   of every old id. */
MD_API md_result md_define_wall_element(md_model *m, int n, const int *ids, int *old2new);
MD_API md_result md_define_model_element(md_model *m, int n, const int *ids, int *old2new);
/* MatDEM d.addFixId(direction, ids) / d.removeFixId: direction 'X','Y','Z' */
MD_API md_result md_add_fix_id(md_model *m, char direction, int n, const int *ids);
MD_API md_result md_remove_fix_id(md_model *m, char direction, int n, const int *ids);
/* explicit move of any elements (walls and fixed DOF too), by (dx, dy, dz) each;
   the work done against contact and body forces is booked as external work */
MD_API md_result md_move_elements(md_model *m, int n, const int *ids,
                                  const md_real *dx, const md_real *dy, const md_real *dz);
/* damping: mVis = vRate * 2 sqrt(m sqrt(kn^2 + ks^2)) for every active element */
MD_API md_result md_set_damping(md_model *m, double vRate);
/* reset the body forces of all actives to gravity g along -Z (mGZ = -m g) */
MD_API md_result md_set_gravity(md_model *m, double g);

/* ==========================================================================
   6. Neighbour matrix
   ========================================================================== */
/* MatDEM d.mo.setNearbyBall: rebuild nBall now (stepping rebuilds by itself
   when the accumulated displacement exceeds half of dSide) */
MD_API md_result md_set_nearby_ball(md_model *m);
/* slot of neighbour j in row i, or -1 */
MD_API int md_find_slot(const md_model *m, int i, int j);

/* ==========================================================================
   7. Bonds and the crack log
   ========================================================================== */
/* Bond every pair (a, b) with a in set 1 and b in set 2 (NULL sets: all
   elements) whose gap Xn <= gap, in both rows. n1/n2 are set sizes. */
MD_API md_result md_connect(md_model *m, int n1, const int *ids1, int n2,
                            const int *ids2, double gap);
MD_API md_result md_connect_all(md_model *m, double gap);
/* unbond such pairs (no crack is logged, no heat: a user's cut) */
MD_API md_result md_break(md_model *m, int n1, const int *ids1, int n2, const int *ids2);
/* number of bonded pairs (each pair once) */
MD_API int64_t md_bond_count(const md_model *m);

/* ==========================================================================
   9. Stepping
   ========================================================================== */
/* one element's period 2 pi sqrt(2m / sqrt(kn^2 + ks^2)) */
MD_API double md_element_period(const md_model *m, int i);
/* standard dT (min period / 50, rounded down to one significant digit) */
MD_API double md_standard_dt(const md_model *m);
MD_API md_result md_set_standard_dt(md_model *m);
/* take n steps of dT */
MD_API md_result md_step(md_model *m, int64_t n);
/* MatDEM d.balance('Standard', x): x * 50 * packNum steps, packNum = elements
   along the model's longest side */
MD_API int64_t md_standard_balance_steps(const md_model *m, double x);
MD_API md_result md_balance_standard(md_model *m, double x);

/* ==========================================================================
   10. Energy bookkeeping
   ========================================================================== */
typedef struct md_energies {
    double kinetic;               /* 1/2 sum m v^2 */
    double elastic;               /* sum over pairs 1/2 (Fn^2/Kn + Fs^2/Ks) */
    double gravity;               /* change of body-force potential since reset */
    double heat[MD_HEAT_COUNT];   /* cumulative since reset */
    double heat_total;
    double work;                  /* external work of explicit moves since reset */
    double mechanical;            /* kinetic + elastic + gravity */
    double budget;                /* mechanical + heat - work - energy0: 0 if closed */
    double budget_relative;       /* |budget| / scale */
    double scale;                 /* energy0 + heat + |work| + |gravity| (J) */
} md_energies;

/* zero heats, work and gravity energy; energy0 = kinetic + elastic now */
MD_API md_result md_energy_reset(md_model *m);
MD_API md_result md_energy(const md_model *m, md_energies *e);

/* ==========================================================================
   11. Read-back: slot forces, wall forces, element stress
   ========================================================================== */
/* force on row element i from slot s (normal + shear), N */
MD_API void md_slot_force(const md_model *m, int i, int s, md_real f[3]);
/* force on each element exerted by the active elements' rows; out arrays
   length aNum; for walls this is the force the model puts on them */
MD_API md_result md_element_contact_force(const md_model *m, md_real *fx, md_real *fy, md_real *fz);
/* element stress tensor of each active element: out has 6 * mNum entries,
   xx yy zz xy xz yz per element, Pa, tension positive */
MD_API md_result md_element_stress(const md_model *m, md_real *out);

#endif /* MATDEM_H */

/* ##########################################################################
   IMPLEMENTATION
   ########################################################################## */
#ifdef MATDEM_IMPLEMENTATION
#ifndef MATDEM_IMPLEMENTATION_DONE
#define MATDEM_IMPLEMENTATION_DONE

#include <math.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#ifdef _OPENMP
#include <omp.h>
#endif

/* ==========================================================================
   1. Configuration and basic types
   ========================================================================== */
#if defined(MD_MALLOC) && defined(MD_REALLOC) && defined(MD_FREE)
#elif !defined(MD_MALLOC) && !defined(MD_REALLOC) && !defined(MD_FREE)
#define MD_MALLOC(sz) malloc(sz)
#define MD_REALLOC(p, sz) realloc(p, sz)
#define MD_FREE(p) free(p)
#else
#error "matdem.h: define all of MD_MALLOC, MD_REALLOC and MD_FREE, or none"
#endif

/* Floating point in the implementation: no fused multiply-add contraction,
   so every slot's arithmetic gives the same bits wherever it runs, whatever
   the user's flags (determinism). (no-math-errno here does not reach sqrt in
   GCC 12, measured: build with -fno-math-errno for speed, see the manual.) */
#if defined(__clang__)
#pragma clang fp contract(off)
#elif defined(__GNUC__)
#pragma GCC push_options
#pragma GCC optimize("no-math-errno", "no-trapping-math", "fp-contract=off")
#define MD__GCC_OPTIONS_PUSHED
#endif

#define MD__PRAGMA(x) _Pragma(#x)
#ifdef _OPENMP
#define MD__OMP_FOR MD__PRAGMA(omp parallel for schedule(static))
#define MD__OMP_FOR_MAX(v) MD__PRAGMA(omp parallel for schedule(static) reduction(max : v))
#define MD__OMP_FOR_SUM(v) MD__PRAGMA(omp parallel for schedule(static) reduction(+ : v))
static int md__thread_count(void) { return omp_get_max_threads(); }
static int md__thread_id(void) { return omp_get_thread_num(); }
#else
#define MD__OMP_FOR
#define MD__OMP_FOR_MAX(v)
#define MD__OMP_FOR_SUM(v)
static int md__thread_count(void) { return 1; }
static int md__thread_id(void) { return 0; }
#endif

#if defined(__GNUC__) || defined(__clang__)
#define MD__INLINE static inline __attribute__((always_inline))
#else
#define MD__INLINE static inline
#endif

#define MD__PI 3.14159265358979323846
#define MD__COMPRESSION_EPS 1e-14 /* Xn below -eps counts as compression */

static md_real md__minr(md_real a, md_real b) { return a < b ? a : b; }

/* allocate n elements of size sz (NULL for n == 0 is not an error) */
static void *md__alloc(size_t n, size_t sz) { return MD_MALLOC(n * sz > 0 ? n * sz : 1); }
static void *md__calloc(size_t n, size_t sz)
{
    void *p = md__alloc(n, sz);
    if (p) memset(p, 0, n * sz);
    return p;
}

/* ==========================================================================
   2. Results and messages
   ========================================================================== */
MD_API const char *md_result_string(md_result r)
{
    static const char *names[MD_RESULT_COUNT] = {
        "ok", "invalid argument", "out of memory", "invalid material",
        "call does not fit the model state", "model unstable", "input/output error",
        "damaged or foreign file"};
    return (r >= 0 && r < MD_RESULT_COUNT) ? names[r] : "unknown result";
}

/* record a refusal: message into m->error and the log callback */
static md_result md__fail(md_model *m, md_result r, const char *fmt, ...)
{
    va_list ap;
    if (!m) return r;
    va_start(ap, fmt);
    vsnprintf(m->error, sizeof m->error, fmt, ap);
    va_end(ap);
    if (m->log) m->log(m->log_user, 0, m->error);
    return r;
}

MD_API const char *md_last_error(const md_model *m) { return m ? m->error : "no model"; }

/* ==========================================================================
   3. Materials: macro <-> micro parameters
   ========================================================================== */
MD_API md_result md_macro_to_micro(const double macro[6], double d, md_micro *out,
                                   char *why, size_t why_size)
{
    double E = macro[0], nu = macro[1], Tu = macro[2], Cu = macro[3];
    double mui = macro[4], rho = macro[5];
    double Kn, Ks, I, s2 = sqrt(2.0);
    const char *bad = NULL;
    if (!(E > 0)) bad = "Young's modulus E must be > 0";
    else if (!(Tu > 0)) bad = "tensile strength Tu must be > 0";
    else if (!(Cu > 0)) bad = "compressive strength Cu must be > 0";
    else if (!(rho > 0)) bad = "density rho must be > 0";
    else if (!(d > 0)) bad = "element diameter d must be > 0";
    else if (!(nu >= 0)) bad = "Poisson ratio must be >= 0";
    else if (nu > 0.2)
        bad = "Poisson ratio (times its rate) > 0.2 gives Ks = Kn(1-5nu)/(1+nu) < 0; "
              "a packing reaches larger nu through its structure, so the rate (0.8) "
              "lowers the input";
    else if (!(mui >= 0.25 * s2))
        bad = "internal friction mui (times its rate) < 0.354 gives a negative "
              "inter-element friction mup";
    if (bad) {
        if (why && why_size) snprintf(why, why_size, "%s", bad);
        return MD_ERR_MATERIAL;
    }
    Kn = s2 * E * d / (4.0 * (1.0 - 2.0 * nu));
    Ks = Kn * (1.0 - 5.0 * nu) / (1.0 + nu);
    out->Kn = Kn;
    out->Ks = Ks;
    out->Xb = (3.0 * Kn + Ks) * Tu * d * d / (6.0 * s2 * Kn * (Kn + Ks));
    out->Fb = Kn * out->Xb;
    I = sqrt(1.0 + mui * mui) + mui;
    I = I * I;
    out->mup = s2 * (I - 2.0) / (2.0 * (1.0 + I));
    out->Fs0 = (1.0 - s2 * out->mup) * Cu * d * d / 6.0;
    out->Mp = rho * d * d * d / s2;
    return MD_OK;
}

MD_API void md_micro_to_macro(const md_micro *p, double d, double macro[6])
{
    double Kn = p->Kn, Ks = p->Ks, s2 = sqrt(2.0), I, s;
    macro[0] = 6.0 * s2 * Kn * (Kn + Ks) / (d * (5.0 * Kn + Ks));
    macro[1] = (Kn - Ks) / (5.0 * Kn + Ks);
    macro[2] = 6.0 * s2 * Kn * (Kn + Ks) * p->Xb / ((3.0 * Kn + Ks) * d * d);
    macro[3] = 6.0 * p->Fs0 / ((1.0 - s2 * p->mup) * d * d);
    /* invert mup = sqrt2 (I - 2) / (2 (1 + I)), I = (sqrt(1 + mui^2) + mui)^2 */
    I = (2.0 * p->mup + 2.0 * s2) / (s2 - 2.0 * p->mup);
    s = sqrt(I);
    macro[4] = (s * s - 1.0) / (2.0 * s);
    macro[5] = p->Mp * s2 / (d * d * d);
}

MD_API md_result md_material_compute(md_material *mat)
{
    double macro[6];
    md_micro p;
    md_result r;
    char why[200];
    int k;
    if (!mat) return MD_ERR_ARG;
    macro[0] = mat->E; macro[1] = mat->nu; macro[2] = mat->Tu;
    macro[3] = mat->Cu; macro[4] = mat->mui; macro[5] = mat->rho;
    for (k = 0; k < 6; k++) {
        if (!(mat->rate[k] > 0)) return MD_ERR_MATERIAL;
        macro[k] *= mat->rate[k];
    }
    r = md_macro_to_micro(macro, mat->d, &p, why, sizeof why);
    if (r != MD_OK) return r;
    /* element values: two element springs in series make the pair */
    mat->kn = 2.0 * p.Kn;
    mat->ks = 2.0 * p.Ks;
    mat->xb = 0.5 * p.Xb;
    mat->fb = mat->kn * mat->xb;
    mat->fs0 = p.Fs0;
    mat->mup = p.mup;
    mat->mass = p.Mp;
    return MD_OK;
}

MD_API md_result md_material_init(md_material *mat, const char *name, double E,
                                  double nu, double Tu, double Cu, double mui,
                                  double rho, double d)
{
    static const double rates[6] = MD_DEFAULT_RATES;
    md_material t;
    md_result r;
    if (!mat) return MD_ERR_ARG;
    memset(&t, 0, sizeof t);
    snprintf(t.name, sizeof t.name, "%s", name ? name : "");
    t.E = E; t.nu = nu; t.Tu = Tu; t.Cu = Cu; t.mui = mui; t.rho = rho; t.d = d;
    memcpy(t.rate, rates, sizeof rates);
    r = md_material_compute(&t);
    if (r == MD_OK) *mat = t;
    return r;
}

/* ==========================================================================
   4. The model: arrays, description, life cycle
   ========================================================================== */
/* The arrays are listed once, in tables, so that growing, permuting and
   freeing them cannot forget one. A field is the address of a pointer member
   and the size of one entry; pointers are read and written with memcpy. */
typedef struct md__field { void *loc; size_t size; } md__field;

static void *md__fget(md__field f) { void *p; memcpy(&p, f.loc, sizeof p); return p; }
static void md__fset(md__field f, void *p) { memcpy(f.loc, &p, sizeof p); }

#define MD__F(arr, x) (arr[n].loc = (void *)&m->x, arr[n].size = sizeof(*m->x), n++)
enum { MD__MAX_FIELDS = 32 };

/* element arrays, length aNum */
static int md__a_fields(md_model *m, md__field *f)
{
    int n = 0;
    MD__F(f, aX); MD__F(f, aY); MD__F(f, aZ); MD__F(f, aR);
    MD__F(f, aKN); MD__F(f, aKS); MD__F(f, aBF); MD__F(f, aFS0); MD__F(f, aMUp);
    MD__F(f, aMatId); MD__F(f, groupId);
    MD__F(f, aDX); MD__F(f, aDY); MD__F(f, aDZ);
    MD__F(f, aMX); MD__F(f, aMY); MD__F(f, aMZ);
    MD__F(f, aX0); MD__F(f, aY0); MD__F(f, aZ0);
    return n;
}

/* active-element arrays, length mNum (energy ones only when tracked) */
static int md__m_fields(md_model *m, md__field *f)
{
    int n = 0, k;
    MD__F(f, mM); MD__F(f, mVis);
    MD__F(f, mVX); MD__F(f, mVY); MD__F(f, mVZ);
    MD__F(f, mAX); MD__F(f, mAY); MD__F(f, mAZ);
    if (m->mVFX) { MD__F(f, mVFX); MD__F(f, mVFY); MD__F(f, mVFZ); } /* only with damping */
    MD__F(f, mGX); MD__F(f, mGY); MD__F(f, mGZ);
    MD__F(f, mFix); MD__F(f, rowEvent);
    if (m->track_energy) {
        for (k = 0; k < MD_HEAT_COUNT; k++) MD__F(f, mHeat[k]);
        MD__F(f, mWork); MD__F(f, mEgrav);
    }
    return n;
}

/* per-slot arrays, mNum x nCol; optional ones are NULL until used */
static int md__slot_fields(md_model *m, md__field *f, int with_null)
{
    int n = 0, k;
    MD__F(f, nBall); MD__F(f, cFilter); MD__F(f, tFilter);
    MD__F(f, nFnX); MD__F(f, nFnY); MD__F(f, nFnZ);
    MD__F(f, bFilter); MD__F(f, nBreak); MD__F(f, nBondRate);
    MD__F(f, nFsX); MD__F(f, nFsY); MD__F(f, nFsZ); MD__F(f, nClump);
    if (!with_null) { /* drop the absent optional arrays */
        int w = 0;
        for (k = 0; k < n; k++)
            if (md__fget(f[k])) f[w++] = f[k];
        n = w;
    }
    return n;
}
#undef MD__F

MD_API md_model_desc md_default_model_desc(void)
{
    md_model_desc d;
    memset(&d, 0, sizeof d);
    d.dims = 3;
    d.gravity = 9.8;
    d.damping_rate = 0.0;
    d.dSide_rate = 0.4;
    d.shear = 1;
    d.track_energy = 1;
    return d;
}

/* grow every array of a table to hold cap entries (slots: cap rows). The new
   entries are not cleared: whoever takes them fills them, and untouched
   capacity costs no resident memory. */
static md_result md__grow_fields(md__field *f, int n, size_t cap)
{
    int k;
    for (k = 0; k < n; k++) {
        void *p = md__fget(f[k]), *q;
        if (!p) continue;
        q = MD_REALLOC(p, cap * f[k].size > 0 ? cap * f[k].size : 1);
        if (!q) return MD_ERR_NOMEM; /* those done so far are only larger */
        md__fset(f[k], q);
    }
    return MD_OK;
}

/* capacity for need entries: exact for one large addition, an eighth more
   than before for many small ones (amortised growth, little slack) */
static int md__grow_cap(int cap, int need)
{
    int more = cap + cap / 8 + 16;
    return need > more ? need : more;
}

static md_result md__reserve_a(md_model *m, int need)
{
    md__field f[MD__MAX_FIELDS];
    int n, cap;
    md_result r;
    if (need <= m->capA) return MD_OK;
    cap = md__grow_cap(m->capA, need);
    n = md__a_fields(m, f);
    r = md__grow_fields(f, n, (size_t)cap);
    if (r != MD_OK) return r;
    m->capA = cap;
    return MD_OK;
}

/* room for need active elements: their arrays and rows of the slot arrays */
static md_result md__reserve_m(md_model *m, int need)
{
    md__field f[MD__MAX_FIELDS];
    int n, cap;
    md_result r;
    if (need <= m->capM) return MD_OK;
    cap = md__grow_cap(m->capM, need);
    n = md__m_fields(m, f);
    if ((r = md__grow_fields(f, n, (size_t)cap)) != MD_OK) return r;
    n = md__slot_fields(m, f, 0);
    if ((r = md__grow_fields(f, n, (size_t)cap * m->nCol)) != MD_OK) return r;
    m->capM = cap;
    return MD_OK;
}

static void md__free_fields(md__field *f, int n)
{
    int k;
    for (k = 0; k < n; k++) { MD_FREE(md__fget(f[k])); md__fset(f[k], NULL); }
}

/* allocate a table's arrays at cap entries each; all or none */
static md_result md__alloc_fields(md__field *f, int n, size_t cap)
{
    int k;
    for (k = 0; k < n; k++) {
        void *p = md__calloc(cap, f[k].size);
        if (!p) { md__free_fields(f, k); return MD_ERR_NOMEM; }
        md__fset(f[k], p);
    }
    return MD_OK;
}

/* the virtual element sits on the last real element (the last wall if there
   are walls) with a quarter of its radius and no stiffness, strength or
   friction, so a slot holding it gives exactly zero force */
static void md__update_virtual(md_model *m)
{
    int v = m->aNum - 1, last = m->aNum - 2;
    m->aX[v] = last >= 0 ? m->aX[last] : 0;
    m->aY[v] = last >= 0 ? m->aY[last] : 0;
    m->aZ[v] = last >= 0 ? m->aZ[last] : 0;
    m->aR[v] = last >= 0 ? 0.25 * m->aR[last] : 0;
    m->aKN[v] = m->aKS[v] = m->aBF[v] = m->aFS0[v] = m->aMUp[v] = 0;
    m->aMatId[v] = -1;
    m->groupId[v] = 0;
    m->aDX[v] = m->aDY[v] = m->aDZ[v] = 0;
    m->aMX[v] = m->aMY[v] = m->aMZ[v] = 0;
    m->aX0[v] = m->aX[v]; m->aY0[v] = m->aY[v]; m->aZ0[v] = m->aZ[v];
}

MD_API md_result md_model_init(md_model *m, const md_model_desc *desc)
{
    md_model_desc d = desc ? *desc : md_default_model_desc();
    md__field f[MD__MAX_FIELDS];
    int n;
    if (!m) return MD_ERR_ARG;
    memset(m, 0, sizeof *m);
    m->log = d.log;
    m->log_user = d.log_user;
    if (d.dims != 2 && d.dims != 3)
        return md__fail(m, MD_ERR_ARG, "md_model_init: dims must be 2 or 3, got %d", d.dims);
    if (!(d.gravity >= 0) || !(d.damping_rate >= 0) || !(d.dSide_rate > 0))
        return md__fail(m, MD_ERR_ARG, "md_model_init: gravity and damping_rate must be >= 0, "
                        "dSide_rate > 0 (got %g, %g, %g)", d.gravity, d.damping_rate, d.dSide_rate);
    m->dims = d.dims;
    m->gravity = d.gravity;
    m->damping_rate = d.damping_rate;
    m->dSide_rate = d.dSide_rate;
    m->dSide = 0; /* set from the mean radius when elements are added */
    m->shear = d.shear ? 1 : 0;
    m->track_energy = d.track_energy ? 1 : 0;
#ifdef MATDEM_REFERENCE_KERNEL
    m->reference_kernel = 1;
#endif
    m->nCol = 1;
    m->aNum = 1; /* the virtual element */
    n = md__a_fields(m, f);
    if (md__alloc_fields(f, n, 16) != MD_OK) return md__fail(m, MD_ERR_NOMEM, "md_model_init: out of memory");
    m->capA = 16;
    n = md__m_fields(m, f);
    if (md__alloc_fields(f, n, 16) != MD_OK) {
        md_model_free(m);
        return md__fail(m, MD_ERR_NOMEM, "md_model_init: out of memory");
    }
    m->capM = 16;
    md__update_virtual(m);
    m->needRebuild = 1;
    return MD_OK;
}

MD_API void md_model_free(md_model *m)
{
    md__field f[MD__MAX_FIELDS];
    int n;
    if (!m) return;
    n = md__a_fields(m, f); md__free_fields(f, n);
    n = md__m_fields(m, f); md__free_fields(f, n);
    n = md__slot_fields(m, f, 1); md__free_fields(f, n);
    MD_FREE(m->Mats); MD_FREE(m->cracks);
    MD_FREE(m->gridStart); MD_FREE(m->gridIds); MD_FREE(m->gridCell);
    MD_FREE(m->rowScratch); MD_FREE(m->nMirror);
    {
        md_log_fn log = m->log;
        void *user = m->log_user;
        memset(m, 0, sizeof *m);
        m->log = log;
        m->log_user = user;
    }
}

MD_API size_t md_memory_bytes(const md_model *m)
{
    md__field f[MD__MAX_FIELDS];
    md_model *w = (md_model *)m; /* the tables take addresses only; nothing is written */
    size_t b = 0;
    int n, k;
    if (!m) return 0;
    n = md__a_fields(w, f);
    for (k = 0; k < n; k++) b += (size_t)m->capA * f[k].size;
    n = md__m_fields(w, f);
    for (k = 0; k < n; k++) b += (size_t)m->capM * f[k].size;
    n = md__slot_fields(w, f, 0);
    for (k = 0; k < n; k++) b += (size_t)m->capM * m->nCol * f[k].size;
    if (m->nMirror) b += (size_t)m->mNum * m->nCol;
    b += m->capGrid * sizeof(int) + m->capGridE * 2 * sizeof(int) + m->capScratch;
    b += (size_t)m->nMat * sizeof(md_material) + (size_t)m->capCrack * sizeof(md_crack);
    return b;
}

MD_API md_result md_add_material(md_model *m, const md_material *mat, int *id)
{
    md_material t, *p;
    md_result r;
    if (!m || !mat) return md__fail(m, MD_ERR_ARG, "md_add_material: NULL argument");
    t = *mat;
    r = md_material_compute(&t);
    if (r != MD_OK) {
        double macro[6] = {t.E * t.rate[0], t.nu * t.rate[1], t.Tu * t.rate[2],
                           t.Cu * t.rate[3], t.mui * t.rate[4], t.rho * t.rate[5]};
        md_micro p2;
        char why[200] = "a rate is not > 0";
        md_macro_to_micro(macro, t.d, &p2, why, sizeof why);
        return md__fail(m, r, "md_add_material '%s': %s", t.name, why);
    }
    p = (md_material *)MD_REALLOC(m->Mats, (size_t)(m->nMat + 1) * sizeof *p);
    if (!p) return md__fail(m, MD_ERR_NOMEM, "md_add_material: out of memory");
    m->Mats = p;
    m->Mats[m->nMat] = t;
    if (id) *id = m->nMat;
    m->nMat++;
    return MD_OK;
}

/* ==========================================================================
   5. Elements: adding, model <-> wall, fixed DOF, explicit moves
   ========================================================================== */
static int md__valid_id(const md_model *m, int id) { return id >= 0 && id < m->aNum - 1; }

/* first-use state of an active element: mass and damping from its material
   and radius, gravity as body force, at rest */
static void md__init_active(md_model *m, int i)
{
    int mat = m->aMatId[i], k;
    double s = 1.0, mass = 0, kn = m->aKN[i], ks = m->aKS[i];
    if (mat >= 0 && mat < m->nMat) {
        s = m->aR[i] / (0.5 * m->Mats[mat].d);
        mass = m->Mats[mat].mass * s * s * s;
    }
    m->mM[i] = (md_real)mass;
    m->mVis[i] = (md_real)(m->damping_rate * 2.0 * sqrt(mass * sqrt(kn * kn + ks * ks)));
    m->mVX[i] = m->mVY[i] = m->mVZ[i] = 0;
    m->mAX[i] = m->mAY[i] = m->mAZ[i] = 0;
    if (m->mVFX) m->mVFX[i] = m->mVFY[i] = m->mVFZ[i] = 0;
    m->mGX[i] = m->mGY[i] = 0;
    m->mGZ[i] = (md_real)(-mass * m->gravity);
    m->mFix[i] = (unsigned char)(m->dims == 2 ? 2 : 0);
    m->rowEvent[i] = 0;
    if (m->track_energy) {
        for (k = 0; k < MD_HEAT_COUNT; k++) m->mHeat[k][i] = 0;
        m->mWork[i] = m->mEgrav[i] = 0;
    }
}

/* sort row i by neighbour id, carrying every slot array along (rows are short) */
static void md__row_sort(md_model *m, int i)
{
    md__field f[MD__MAX_FIELDS];
    int nf = md__slot_fields(m, f, 0), W = m->nCol, a, b, k;
    int *nb = m->nBall + (size_t)i * W;
    unsigned char tmp[16];
    for (a = 1; a < W; a++)
        for (b = a; b > 0 && nb[b - 1] > nb[b]; b--)
            for (k = 0; k < nf; k++) {
                char *p = (char *)md__fget(f[k]) + ((size_t)i * W + b) * f[k].size;
                memcpy(tmp, p - f[k].size, f[k].size);
                memcpy(p - f[k].size, p, f[k].size);
                memcpy(p, tmp, f[k].size);
            }
}

/* fill slot s of row i as an empty (virtual) slot */
static void md__slot_clear(md_model *m, size_t s)
{
    m->nBall[s] = m->aNum - 1;
    m->cFilter[s] = m->tFilter[s] = 0;
    m->nFnX[s] = m->nFnY[s] = m->nFnZ[s] = 0;
    if (m->bFilter) { m->bFilter[s] = 0; m->nBreak[s] = 0; m->nBondRate[s] = 1; }
    if (m->nFsX) m->nFsX[s] = m->nFsY[s] = m->nFsZ[s] = 0;
    if (m->nClump) m->nClump[s] = 0;
}

static void md__copy_slot_mirrored(md_model *m, size_t to, size_t from)
{
    m->nFnX[to] = -m->nFnX[from]; m->nFnY[to] = -m->nFnY[from]; m->nFnZ[to] = -m->nFnZ[from];
    if (m->bFilter) { m->bFilter[to] = m->bFilter[from]; m->nBondRate[to] = m->nBondRate[from]; }
    if (m->nFsX) { m->nFsX[to] = -m->nFsX[from]; m->nFsY[to] = -m->nFsY[from]; m->nFsZ[to] = -m->nFsZ[from]; }
    if (m->nClump) m->nClump[to] = m->nClump[from];
}

static md_result md__rebuild(md_model *m);
static void md__renumber_extra(md_model *m, const int *old2new, int aOld);

/* Renumber every element: old id o becomes old2new[o] (-1: deleted), the
   first mNew new ids are active, aNew counts the virtual element, which must
   map to aNew - 1. All memory is taken before anything changes, so a refusal
   leaves the model as it was. Rows of elements that stay active keep their
   slots (ids remapped, re-sorted); rows of new actives take the mirrored
   state of their partners after the rebuild at the end. */
static md_result md__renumber(md_model *m, const int *old2new, int mNew, int aNew)
{
    md__field fa[MD__MAX_FIELDS], fm[MD__MAX_FIELDS], fs[MD__MAX_FIELDS];
    void *na[MD__MAX_FIELDS], *nm[MD__MAX_FIELDS], *ns[MD__MAX_FIELDS];
    int nfa = md__a_fields(m, fa), nfm = md__m_fields(m, fm), nfs = md__slot_fields(m, fs, 0);
    int aOld = m->aNum, mOld = m->mNum, W = m->nCol, capA = aNew > 16 ? aNew : 16;
    int capM = mNew > 16 ? mNew : 16, k, o, i, s, ok = 1;
    int *new2old = (int *)md__alloc((size_t)aNew, sizeof(int));
    unsigned char *fresh = (unsigned char *)md__calloc((size_t)capM, 1);
    if (!new2old || !fresh) ok = 0;
    for (k = 0; k < nfa; k++) ok &= (na[k] = md__calloc((size_t)capA, fa[k].size)) != NULL;
    for (k = 0; k < nfm; k++) ok &= (nm[k] = md__calloc((size_t)capM, fm[k].size)) != NULL;
    for (k = 0; k < nfs; k++) ok &= (ns[k] = md__calloc((size_t)capM * W, fs[k].size)) != NULL;
    if (!ok) {
        for (k = 0; k < nfa; k++) MD_FREE(na[k]);
        for (k = 0; k < nfm; k++) MD_FREE(nm[k]);
        for (k = 0; k < nfs; k++) MD_FREE(ns[k]);
        MD_FREE(new2old); MD_FREE(fresh);
        return MD_ERR_NOMEM;
    }
    for (i = 0; i < aNew; i++) new2old[i] = -1;
    for (o = 0; o < aOld; o++)
        if (old2new[o] >= 0) new2old[old2new[o]] = o;
    /* element and active arrays */
    for (i = 0; i < aNew; i++) {
        o = new2old[i];
        for (k = 0; k < nfa; k++)
            memcpy((char *)na[k] + (size_t)i * fa[k].size, (char *)md__fget(fa[k]) + (size_t)o * fa[k].size, fa[k].size);
        if (i < mNew && o < mOld)
            for (k = 0; k < nfm; k++)
                memcpy((char *)nm[k] + (size_t)i * fm[k].size, (char *)md__fget(fm[k]) + (size_t)o * fm[k].size, fm[k].size);
        if (i < mNew && o >= mOld) fresh[i] = 1;
    }
    /* rows: copy, remap ids (deleted neighbours dropped), pad with the new virtual */
    for (i = 0; i < mNew && nfs > 0; i++) {
        int w = 0;
        o = new2old[i];
        if (o < mOld)
            for (s = 0; s < W; s++) {
                size_t from = (size_t)o * W + s;
                int j = m->nBall[from], nj = old2new[j];
                if (j == aOld - 1 || nj < 0) continue;
                for (k = 0; k < nfs; k++)
                    memcpy((char *)ns[k] + ((size_t)i * W + w) * fs[k].size,
                           (char *)md__fget(fs[k]) + from * fs[k].size, fs[k].size);
                ((int *)ns[0])[(size_t)i * W + w] = nj;
                w++;
            }
        for (; w < W; w++) ((int *)ns[0])[(size_t)i * W + w] = -1; /* marked, cleared below */
    }
    /* commit */
    for (k = 0; k < nfa; k++) { MD_FREE(md__fget(fa[k])); md__fset(fa[k], na[k]); }
    for (k = 0; k < nfm; k++) { MD_FREE(md__fget(fm[k])); md__fset(fm[k], nm[k]); }
    for (k = 0; k < nfs; k++) { MD_FREE(md__fget(fs[k])); md__fset(fs[k], ns[k]); }
    m->aNum = aNew; m->mNum = mNew; m->capA = capA; m->capM = capM;
    for (i = 0; i < mNew; i++) {
        if (m->nBall) {
            for (s = 0; s < W; s++)
                if (m->nBall[(size_t)i * W + s] < 0) md__slot_clear(m, (size_t)i * W + s);
            md__row_sort(m, i);
        }
        if (fresh[i]) md__init_active(m, i);
    }
    md__update_virtual(m);
    md__renumber_extra(m, old2new, aOld);
    m->needRebuild = 1;
    /* new actives: rebuild, then take their partners' state, mirrored */
    if (md__rebuild(m) == MD_OK)
        for (i = 0; i < mNew; i++) {
            if (!fresh[i]) continue;
            for (s = 0; s < m->nCol; s++) {
                size_t a = (size_t)i * m->nCol + s;
                int j = m->nBall[a], t;
                if (j >= mNew || fresh[j]) continue;
                t = md_find_slot(m, j, i);
                if (t >= 0) md__copy_slot_mirrored(m, a, (size_t)j * m->nCol + t);
            }
        }
    MD_FREE(new2old); MD_FREE(fresh);
    return MD_OK;
}

/* ids held outside the arrays: the crack log (groups join here later) */
static void md__renumber_extra(md_model *m, const int *old2new, int aOld)
{
    int64_t c;
    for (c = 0; c < m->nCrack; c++) {
        md_crack *k = &m->cracks[c];
        k->i = (k->i >= 0 && k->i < aOld) ? old2new[k->i] : -1;
        k->j = (k->j >= 0 && k->j < aOld) ? old2new[k->j] : -1;
    }
}

/* dSide = dSide_rate * mean radius of the real elements */
static void md__set_dside(md_model *m)
{
    double sum = 0;
    int e, n = m->aNum - 1;
    for (e = 0; e < n; e++) sum += m->aR[e];
    if (n > 0) m->dSide = m->dSide_rate * sum / n;
}

MD_API md_result md_add_elements(md_model *m, const md_obj *obj, int mat_id,
                                 md_kind kind, int *first_id)
{
    int n, e, aOld, mOld, vOld, first;
    const md_material *mat;
    md_result r;
    if (!m || !obj) return md__fail(m, MD_ERR_ARG, "md_add_elements: NULL argument");
    n = obj->n;
    if (n < 0 || (n > 0 && (!obj->x || !obj->y || !obj->z || !obj->r)))
        return md__fail(m, MD_ERR_ARG, "md_add_elements: need n >= 0 and x, y, z, r arrays");
    if (kind != MD_MODEL && kind != MD_WALL)
        return md__fail(m, MD_ERR_ARG, "md_add_elements: kind must be MD_MODEL or MD_WALL");
    if (mat_id < 0 || mat_id >= m->nMat)
        return md__fail(m, MD_ERR_ARG, "md_add_elements: material %d does not exist (%d materials)", mat_id, m->nMat);
    for (e = 0; e < n; e++) {
        if (!(obj->r[e] > 0) || !isfinite(obj->r[e]) || !isfinite(obj->x[e]) ||
            !isfinite(obj->y[e]) || !isfinite(obj->z[e]))
            return md__fail(m, MD_ERR_ARG, "md_add_elements: element %d of the object has radius %g at "
                            "(%g, %g, %g): radius must be > 0 and coordinates finite", e,
                            (double)obj->r[e], (double)obj->x[e], (double)obj->y[e], (double)obj->z[e]);
        if (m->dims == 2 && obj->y[e] != 0)
            return md__fail(m, MD_ERR_ARG, "md_add_elements: 2D model, but element %d of the object "
                            "has y = %g (must be 0)", e, (double)obj->y[e]);
    }
    if (n == 0) { if (first_id) *first_id = kind == MD_MODEL ? m->mNum : m->aNum - 1; return MD_OK; }
    if (md__reserve_a(m, m->aNum + n) != MD_OK)
        return md__fail(m, MD_ERR_NOMEM, "md_add_elements: out of memory");
    mat = &m->Mats[mat_id];
    aOld = m->aNum; mOld = m->mNum; vOld = aOld - 1;
    /* append as walls before the virtual element */
    for (e = 0; e < n; e++) {
        int id = vOld + e;
        double s = obj->r[e] / (0.5 * mat->d);
        m->aX[id] = obj->x[e]; m->aY[id] = obj->y[e]; m->aZ[id] = obj->z[e];
        m->aR[id] = obj->r[e];
        m->aKN[id] = (md_real)(mat->kn * s);
        m->aKS[id] = (md_real)(mat->ks * s);
        m->aBF[id] = (md_real)(mat->fb * s * s * s);
        m->aFS0[id] = (md_real)(mat->fs0 * s * s);
        m->aMUp[id] = (md_real)mat->mup;
        m->aMatId[id] = mat_id;
        m->groupId[id] = obj->groupId ? obj->groupId[e] : 0;
        m->aDX[id] = m->aDY[id] = m->aDZ[id] = 0;
        m->aMX[id] = m->aMY[id] = m->aMZ[id] = 0;
        m->aX0[id] = m->aX[id]; m->aY0[id] = m->aY[id]; m->aZ0[id] = m->aZ[id];
    }
    m->aNum = aOld + n;
    md__update_virtual(m);
    first = vOld;
    if (m->nBall) { /* padding follows the virtual element */
        size_t s, ns = (size_t)m->mNum * m->nCol;
        for (s = 0; s < ns; s++)
            if (m->nBall[s] == vOld) m->nBall[s] = m->aNum - 1;
    }
    if (kind == MD_MODEL && mOld == vOld) {
        /* no walls yet: the new elements already hold the ids mOld.., so they
           join the actives in place, without renumbering (no second copy) */
        size_t s;
        if (md__reserve_m(m, mOld + n) != MD_OK) {
            for (s = 0; m->nBall && s < (size_t)mOld * m->nCol; s++)
                if (m->nBall[s] == m->aNum - 1) m->nBall[s] = vOld;
            m->aNum = aOld;
            md__update_virtual(m);
            return md__fail(m, MD_ERR_NOMEM, "md_add_elements: out of memory");
        }
        m->mNum = mOld + n;
        for (e = mOld; e < m->mNum; e++) md__init_active(m, e);
        for (s = (size_t)mOld * m->nCol; m->nBall && s < (size_t)m->mNum * m->nCol; s++) md__slot_clear(m, s);
        first = mOld;
    } else if (kind == MD_MODEL) {
        int *old2new = (int *)md__alloc((size_t)m->aNum, sizeof(int));
        if (!old2new) r = MD_ERR_NOMEM;
        else {
            for (e = 0; e < m->aNum; e++)
                old2new[e] = e < mOld ? e : e < vOld ? e + n : e < vOld + n ? mOld + (e - vOld) : e;
            r = md__renumber(m, old2new, mOld + n, m->aNum);
            MD_FREE(old2new);
        }
        if (r != MD_OK) { /* undo the append */
            size_t s, ns = m->nBall ? (size_t)m->mNum * m->nCol : 0;
            for (s = 0; s < ns; s++)
                if (m->nBall[s] == m->aNum - 1) m->nBall[s] = vOld;
            m->aNum = aOld;
            md__update_virtual(m);
            return md__fail(m, r, "md_add_elements: out of memory");
        }
        first = mOld;
    }
    md__set_dside(m);
    m->needRebuild = 1;
    if (first_id) *first_id = first;
    return MD_OK;
}

/* stable partition: actives first (is_active[e] != 0), then walls */
static md_result md__redefine(md_model *m, const unsigned char *is_active, int *old2new_out)
{
    int a = m->aNum, e, mNew = 0, w;
    int *old2new = (int *)md__alloc((size_t)a, sizeof(int));
    md_result r;
    if (!old2new) return MD_ERR_NOMEM;
    for (e = 0; e < a - 1; e++) mNew += is_active[e] ? 1 : 0;
    w = mNew;
    for (e = 0, mNew = 0; e < a - 1; e++) old2new[e] = is_active[e] ? mNew++ : w++;
    old2new[a - 1] = a - 1;
    r = md__renumber(m, old2new, mNew, a);
    if (r == MD_OK && old2new_out) memcpy(old2new_out, old2new, (size_t)a * sizeof(int));
    MD_FREE(old2new);
    return r;
}

static md_result md__define_kind(md_model *m, int n, const int *ids, int *old2new,
                                 int to_active, const char *fn)
{
    unsigned char *act;
    int e;
    md_result r;
    if (!m || n < 0 || (n > 0 && !ids)) return md__fail(m, MD_ERR_ARG, "%s: need n >= 0 and ids", fn);
    for (e = 0; e < n; e++)
        if (!md__valid_id(m, ids[e]))
            return md__fail(m, MD_ERR_ARG, "%s: id %d (entry %d) is not an element (0..%d)", fn, ids[e], e, m->aNum - 2);
    act = (unsigned char *)md__alloc((size_t)m->aNum, 1);
    if (!act) return md__fail(m, MD_ERR_NOMEM, "%s: out of memory", fn);
    for (e = 0; e < m->aNum; e++) act[e] = (unsigned char)(e < m->mNum);
    for (e = 0; e < n; e++) act[ids[e]] = (unsigned char)to_active;
    r = md__redefine(m, act, old2new);
    MD_FREE(act);
    if (r != MD_OK) return md__fail(m, r, "%s: out of memory", fn);
    return MD_OK;
}

MD_API md_result md_define_wall_element(md_model *m, int n, const int *ids, int *old2new)
{
    return md__define_kind(m, n, ids, old2new, 0, "md_define_wall_element");
}

MD_API md_result md_define_model_element(md_model *m, int n, const int *ids, int *old2new)
{
    return md__define_kind(m, n, ids, old2new, 1, "md_define_model_element");
}

static int md__dir_bit(char d)
{
    return (d == 'X' || d == 'x') ? 1 : (d == 'Y' || d == 'y') ? 2 : (d == 'Z' || d == 'z') ? 4 : 0;
}

static md_result md__fix(md_model *m, char direction, int n, const int *ids, int on, const char *fn)
{
    int bit = md__dir_bit(direction), e;
    if (!m || n < 0 || (n > 0 && !ids)) return md__fail(m, MD_ERR_ARG, "%s: need n >= 0 and ids", fn);
    if (!bit) return md__fail(m, MD_ERR_ARG, "%s: direction must be 'X', 'Y' or 'Z', got '%c'", fn, direction);
    if (!on && bit == 2 && m->dims == 2)
        return md__fail(m, MD_ERR_STATE, "%s: a 2D model keeps Y fixed for every element", fn);
    for (e = 0; e < n; e++)
        if (ids[e] < 0 || ids[e] >= m->mNum)
            return md__fail(m, MD_ERR_ARG, "%s: id %d (entry %d) is not an active element (0..%d); "
                            "walls never move by themselves", fn, ids[e], e, m->mNum - 1);
    for (e = 0; e < n; e++) {
        int i = ids[e];
        if (on) {
            m->mFix[i] |= (unsigned char)bit;
            if (bit == 1) m->mVX[i] = m->mAX[i] = 0;
            if (bit == 2) m->mVY[i] = m->mAY[i] = 0;
            if (bit == 4) m->mVZ[i] = m->mAZ[i] = 0;
        } else {
            m->mFix[i] &= (unsigned char)~bit;
        }
    }
    return MD_OK;
}

MD_API md_result md_add_fix_id(md_model *m, char direction, int n, const int *ids)
{
    return md__fix(m, direction, n, ids, 1, "md_add_fix_id");
}

MD_API md_result md_remove_fix_id(md_model *m, char direction, int n, const int *ids)
{
    return md__fix(m, direction, n, ids, 0, "md_remove_fix_id");
}

MD_API md_result md_move_elements(md_model *m, int n, const int *ids,
                                  const md_real *dx, const md_real *dy, const md_real *dz)
{
    int e;
    if (!m || n < 0 || (n > 0 && (!ids || !dx || !dy || !dz)))
        return md__fail(m, MD_ERR_ARG, "md_move_elements: need n >= 0, ids and dx, dy, dz");
    for (e = 0; e < n; e++) {
        if (!md__valid_id(m, ids[e]))
            return md__fail(m, MD_ERR_ARG, "md_move_elements: id %d (entry %d) is not an element (0..%d)",
                            ids[e], e, m->aNum - 2);
        if (!isfinite(dx[e]) || !isfinite(dy[e]) || !isfinite(dz[e]))
            return md__fail(m, MD_ERR_ARG, "md_move_elements: entry %d moves by a non-finite amount", e);
        if (m->dims == 2 && dy[e] != 0)
            return md__fail(m, MD_ERR_ARG, "md_move_elements: 2D model, entry %d has dy = %g", e, (double)dy[e]);
    }
    for (e = 0; e < n; e++) {
        int i = ids[e];
        m->aX[i] += dx[e]; m->aY[i] += dy[e]; m->aZ[i] += dz[e];
        m->aMX[i] += dx[e]; m->aMY[i] += dy[e]; m->aMZ[i] += dz[e];
    }
    if (n > 0) m->anyMoved = 1;
    md__update_virtual(m);
    return MD_OK;
}

MD_API md_result md_set_damping(md_model *m, double vRate)
{
    int i;
    if (!m || !(vRate >= 0) || !isfinite(vRate))
        return md__fail(m, MD_ERR_ARG, "md_set_damping: vRate must be >= 0 and finite");
    m->damping_rate = vRate;
    for (i = 0; i < m->mNum; i++) {
        double kn = m->aKN[i], ks = m->aKS[i];
        m->mVis[i] = (md_real)(vRate * 2.0 * sqrt(m->mM[i] * sqrt(kn * kn + ks * ks)));
    }
    return MD_OK;
}

MD_API md_result md_set_gravity(md_model *m, double g)
{
    int i;
    if (!m || !isfinite(g)) return md__fail(m, MD_ERR_ARG, "md_set_gravity: g must be finite");
    m->gravity = g;
    for (i = 0; i < m->mNum; i++) {
        m->mGX[i] = m->mGY[i] = 0;
        m->mGZ[i] = (md_real)(-m->mM[i] * g);
    }
    return MD_OK;
}

/* ==========================================================================
   6. Neighbour matrix: cell grid, rows, state kept across rebuilds
   ========================================================================== */
/* Cell grid over the real elements: cells of edge h >= the largest pair search
   range (2 Rmax + dSide), so a row's candidates lie in the 27 cells around it.
   Elements are counting-sorted by cell; within a cell ids ascend. */
static md_result md__grid_build(md_model *m)
{
    int nE = m->aNum - 1, e, k;
    double lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0}, rmax = 0, h;
    size_t cells;
    const md_real *P[3];
    P[0] = m->aX; P[1] = m->aY; P[2] = m->aZ;
    for (e = 0; e < nE; e++) {
        for (k = 0; k < 3; k++) {
            double v = P[k][e];
            if (e == 0 || v < lo[k]) lo[k] = v;
            if (e == 0 || v > hi[k]) hi[k] = v;
        }
        if (m->aR[e] > rmax) rmax = m->aR[e];
    }
    h = 2.0 * rmax + m->dSide;
    if (!(h > 0)) h = 1.0;
    for (;;) { /* at most about two cells per element */
        for (k = 0, cells = 1; k < 3; k++) {
            double n = floor((hi[k] - lo[k]) / h) + 1.0;
            if (n > 1e6) n = 1e6;
            m->gridN[k] = (int)n;
            cells *= (size_t)m->gridN[k];
        }
        if (cells <= 2 * (size_t)nE + 8) break;
        h *= 1.26;
    }
    m->gridH = h;
    for (k = 0; k < 3; k++) m->gridOrigin[k] = lo[k];
    if (cells + 1 > m->capGrid) {
        int *p = (int *)MD_REALLOC(m->gridStart, (cells + 1) * sizeof(int));
        if (!p) return MD_ERR_NOMEM;
        m->gridStart = p;
        m->capGrid = cells + 1;
    }
    if ((size_t)m->aNum > m->capGridE) {
        int *a = (int *)MD_REALLOC(m->gridIds, (size_t)m->aNum * sizeof(int)), *b;
        if (!a) return MD_ERR_NOMEM;
        m->gridIds = a;
        b = (int *)MD_REALLOC(m->gridCell, (size_t)m->aNum * sizeof(int));
        if (!b) return MD_ERR_NOMEM;
        m->gridCell = b;
        m->capGridE = (size_t)m->aNum;
    }
    memset(m->gridStart, 0, (cells + 1) * sizeof(int));
    for (e = 0; e < nE; e++) {
        int c[3];
        for (k = 0; k < 3; k++) {
            c[k] = (int)((P[k][e] - lo[k]) / h);
            if (c[k] < 0) c[k] = 0;
            if (c[k] >= m->gridN[k]) c[k] = m->gridN[k] - 1;
        }
        m->gridCell[e] = (c[2] * m->gridN[1] + c[1]) * m->gridN[0] + c[0];
        m->gridStart[m->gridCell[e] + 1]++;
    }
    for (k = 0; k < (int)cells; k++) m->gridStart[k + 1] += m->gridStart[k];
    for (e = 0; e < nE; e++) m->gridIds[m->gridStart[m->gridCell[e]]++] = e;
    for (k = (int)cells; k > 0; k--) m->gridStart[k] = m->gridStart[k - 1];
    m->gridStart[0] = 0;
    return MD_OK;
}

/* index of the first id >= i in an ascending row of W ids (branch free: the
   steps depend only on W, so they are predicted) */
MD__INLINE int md__lower_bound(const int *row, int W, int i)
{
    int lo = 0, n = W;
    while (n > 1) {
        const int half = n / 2;
        lo = row[lo + half - 1] < i ? lo + half : lo;
        n -= half;
    }
    return lo + (row[lo] < i);
}

/* is j within the search range of i (gap < dSide)? */
MD__INLINE int md__in_range(const md_model *m, int i, int j)
{
    md_real dx = m->aX[j] - m->aX[i], dy = m->aY[j] - m->aY[i], dz = m->aZ[j] - m->aZ[i];
    md_real rr = m->aR[i] + m->aR[j] + (md_real)m->dSide;
    return dx * dx + dy * dy + dz * dz < rr * rr;
}

/* candidates of row i from the grid: count, and the first cap of them in out */
static int md__row_candidates(const md_model *m, int i, int *out, int cap)
{
    int c = m->gridCell[i], cx = c % m->gridN[0], cy = (c / m->gridN[0]) % m->gridN[1];
    int cz = c / (m->gridN[0] * m->gridN[1]), x, y, z, k, n = 0;
    for (z = cz - 1; z <= cz + 1; z++) {
        if (z < 0 || z >= m->gridN[2]) continue;
        for (y = cy - 1; y <= cy + 1; y++) {
            if (y < 0 || y >= m->gridN[1]) continue;
            for (x = cx - 1; x <= cx + 1; x++) {
                int cell;
                if (x < 0 || x >= m->gridN[0]) continue;
                cell = (z * m->gridN[1] + y) * m->gridN[0] + x;
                for (k = m->gridStart[cell]; k < m->gridStart[cell + 1]; k++) {
                    int j = m->gridIds[k];
                    if (j == i || !md__in_range(m, i, j)) continue;
                    if (n < cap) out[n] = j;
                    n++;
                }
            }
        }
    }
    return n;
}

/* does slot s hold state a rebuild must keep even out of range (bond, clump)? */
MD__INLINE int md__slot_kept(const md_model *m, size_t s)
{
    return (m->bFilter && m->bFilter[s]) || (m->nClump && m->nClump[s] != 0);
}

/* count of row i after a rebuild: grid candidates + kept slots out of range */
static int md__row_count(const md_model *m, int i)
{
    int n = md__row_candidates(m, i, NULL, 0), s, W = m->nBall ? m->nCol : 0;
    for (s = 0; s < W; s++) {
        size_t a = (size_t)i * W + s;
        int j = m->nBall[a];
        if (j != m->aNum - 1 && md__slot_kept(m, a) && !md__in_range(m, i, j)) n++;
    }
    return n;
}

/* change the row width to Wn, keeping every row's first min(W, Wn) slots */
static md_result md__restride(md_model *m, int Wn)
{
    md__field f[MD__MAX_FIELDS];
    int nf = md__slot_fields(m, f, 0), W = m->nCol, k, i, s;
    size_t rows = (size_t)m->capM;
    if (Wn == W) return MD_OK;
    for (k = 0; k < nf; k++) {
        char *p = (char *)md__fget(f[k]);
        size_t z = f[k].size;
        if (Wn > W) {
            p = (char *)MD_REALLOC(p, rows * Wn * z);
            if (!p) return MD_ERR_NOMEM; /* arrays done so far are only larger */
            md__fset(f[k], p);
            for (i = m->mNum - 1; i >= 0; i--) memmove(p + (size_t)i * Wn * z, p + (size_t)i * W * z, (size_t)W * z);
        } else {
            for (i = 0; i < m->mNum; i++) memmove(p + (size_t)i * Wn * z, p + (size_t)i * W * z, (size_t)Wn * z);
        }
    }
    m->nCol = Wn;
    if (Wn > W)
        for (i = 0; i < m->mNum; i++)
            for (s = W; s < Wn; s++) md__slot_clear(m, (size_t)i * Wn + s);
    if (Wn < W) /* give the memory back; a failed shrink keeps the larger block */
        for (k = 0; k < nf; k++) {
            void *q = MD_REALLOC(md__fget(f[k]), rows * Wn * f[k].size);
            if (q) md__fset(f[k], q);
        }
    return MD_OK;
}

/* allocate the per-slot arrays a scene needs, at the present width */
static md_result md__ensure_slots(md_model *m)
{
    size_t n = (size_t)m->capM * m->nCol, s;
    if (m->nBall) return MD_OK;
    m->nBall = (int *)md__alloc(n, sizeof(int));
    m->cFilter = (unsigned char *)md__calloc(n, 1);
    m->tFilter = (unsigned char *)md__calloc(n, 1);
    m->nFnX = (md_real *)md__calloc(n, sizeof(md_real));
    m->nFnY = (md_real *)md__calloc(n, sizeof(md_real));
    m->nFnZ = (md_real *)md__calloc(n, sizeof(md_real));
    if (m->shear) {
        m->nFsX = (md_real *)md__calloc(n, sizeof(md_real));
        m->nFsY = (md_real *)md__calloc(n, sizeof(md_real));
        m->nFsZ = (md_real *)md__calloc(n, sizeof(md_real));
    }
    if (!m->nBall || !m->cFilter || !m->tFilter || !m->nFnX || !m->nFnY || !m->nFnZ ||
        (m->shear && (!m->nFsX || !m->nFsY || !m->nFsZ))) {
        md__field f[MD__MAX_FIELDS];
        int nf = md__slot_fields(m, f, 1);
        md__free_fields(f, nf);
        return MD_ERR_NOMEM;
    }
    for (s = 0; s < n; s++) m->nBall[s] = m->aNum - 1;
    return MD_OK;
}

/* bond arrays (bFilter, nBreak, nBondRate = 1), allocated at the first bond */
static md_result md__ensure_bonds(md_model *m)
{
    size_t n = (size_t)m->capM * m->nCol, s;
    unsigned char *b, *k;
    md_real *r;
    if (m->bFilter) return MD_OK;
    b = (unsigned char *)md__calloc(n, 1);
    k = (unsigned char *)md__calloc(n, 1);
    r = (md_real *)md__alloc(n, sizeof(md_real));
    if (!b || !k || !r) { MD_FREE(b); MD_FREE(k); MD_FREE(r); return MD_ERR_NOMEM; }
    for (s = 0; s < n; s++) r[s] = 1;
    m->bFilter = b; m->nBreak = k; m->nBondRate = r;
    return MD_OK;
}

/* rebuild row i in place: new ids = candidates + kept slots, sorted; each
   slot that stays keeps all of its state, new slots start empty */
static void md__row_update(md_model *m, int i, unsigned char *scratch)
{
    md__field f[MD__MAX_FIELDS];
    int nf = md__slot_fields(m, f, 0), W = m->nCol, k, s, n, a, b, kept;
    size_t base = (size_t)i * W, off = 0;
    char *old[MD__MAX_FIELDS];
    const unsigned char *oldB = NULL;
    const md_real *oldC = NULL;
    int *ids = (int *)scratch, *oldIds;
    for (k = 0; k < nf; k++) { /* copy the old row out */
        old[k] = (char *)scratch + (size_t)W * sizeof(int) + off;
        memcpy(old[k], (char *)md__fget(f[k]) + base * f[k].size, (size_t)W * f[k].size);
        off += (size_t)W * f[k].size;
        if (f[k].loc == (void *)&m->bFilter) oldB = (const unsigned char *)old[k];
        if (f[k].loc == (void *)&m->nClump) oldC = (const md_real *)old[k];
    }
    oldIds = (int *)old[0];
    n = md__row_candidates(m, i, ids, W);
    for (s = 0; s < W; s++) {
        int j = oldIds[s];
        if (j == m->aNum - 1) continue;
        kept = (oldB && oldB[s]) || (oldC && oldC[s] != 0);
        if (kept && !md__in_range(m, i, j) && n < W) ids[n++] = j;
    }
    for (a = 1; a < n; a++) /* insertion sort: rows are short */
        for (b = a; b > 0 && ids[b - 1] > ids[b]; b--) { int t = ids[b]; ids[b] = ids[b - 1]; ids[b - 1] = t; }
    for (s = 0, a = 0; s < W; s++) {
        size_t dst = base + s;
        if (s >= n) { md__slot_clear(m, dst); continue; }
        while (a < W && oldIds[a] < ids[s]) a++;
        if (a < W && oldIds[a] == ids[s])
            for (k = 0; k < nf; k++)
                memcpy((char *)md__fget(f[k]) + dst * f[k].size, old[k] + (size_t)a * f[k].size, f[k].size);
        else
            md__slot_clear(m, dst);
        m->nBall[dst] = ids[s];
    }
}

/* nMirror: for each slot (i, s) with an active neighbour j, the slot of i in
   row j, so the fast kernel writes a pair's mirror without a search. One
   byte a slot; rows wider than 255 go without (the kernel searches). */
static md_result md__mirror_build(md_model *m)
{
    const int W = m->nCol;
    const size_t n = (size_t)m->mNum * W;
    unsigned char *p;
    int i;
    if (W > 255 || n == 0) { MD_FREE(m->nMirror); m->nMirror = NULL; return MD_OK; }
    p = (unsigned char *)MD_REALLOC(m->nMirror, n);
    if (!p) { MD_FREE(m->nMirror); m->nMirror = NULL; return MD_ERR_NOMEM; }
    m->nMirror = p;
    MD__OMP_FOR
    for (i = 0; i < m->mNum; i++) {
        int s;
        for (s = 0; s < W; s++) {
            const size_t a = (size_t)i * W + s;
            const int j = m->nBall[a];
            m->nMirror[a] = (unsigned char)(j < m->mNum ? md__lower_bound(m->nBall + (size_t)j * W, W, i) : 0);
        }
    }
    return MD_OK;
}

static md_result md__rebuild(md_model *m)
{
    md__field f[MD__MAX_FIELDS];
    int nf, i, e, maxc = 0, threads = md__thread_count();
    size_t per, rec = 0;
    md_result r;
    if (m->mNum > 0) {
        if ((r = md__grid_build(m)) != MD_OK) return r;
        MD__OMP_FOR_MAX(maxc)
        for (i = 0; i < m->mNum; i++) {
            int c = md__row_count(m, i);
            if (c > maxc) maxc = c;
        }
        if (maxc < 1) maxc = 1;
        if (!m->nBall) m->nCol = maxc; /* first build: allocate at the final width */
        if ((r = md__ensure_slots(m)) != MD_OK) return r;
        if (maxc > m->nCol && (r = md__restride(m, maxc)) != MD_OK) return r;
        nf = md__slot_fields(m, f, 0);
        for (i = 0; i < nf; i++) rec += f[i].size;
        per = (size_t)m->nCol * (rec + sizeof(int));
        per = (per + 63) / 64 * 64;
        if (per * threads > m->capScratch) {
            unsigned char *p = (unsigned char *)MD_REALLOC(m->rowScratch, per * threads);
            if (!p) return MD_ERR_NOMEM;
            m->rowScratch = p;
            m->capScratch = per * threads;
        }
#ifdef _OPENMP
#pragma omp parallel
#endif
        {
            unsigned char *mine = m->rowScratch + per * (size_t)md__thread_id();
            int row;
#ifdef _OPENMP
#pragma omp for schedule(static)
#endif
            for (row = 0; row < m->mNum; row++) md__row_update(m, row, mine);
        }
        if (maxc < m->nCol && (r = md__restride(m, maxc)) != MD_OK) return r;
        if ((r = md__mirror_build(m)) != MD_OK) return r;
    }
    for (e = 0; e < m->aNum; e++) { m->aX0[e] = m->aX[e]; m->aY0[e] = m->aY[e]; m->aZ0[e] = m->aZ[e]; }
    m->needRebuild = 0;
    m->nRebuild++;
    return MD_OK;
}

MD_API md_result md_set_nearby_ball(md_model *m)
{
    md_result r;
    if (!m) return MD_ERR_ARG;
    r = md__rebuild(m);
    if (r != MD_OK) return md__fail(m, r, "md_set_nearby_ball: out of memory");
    return MD_OK;
}

static md_result md__ensure_rows(md_model *m)
{
    return m->needRebuild || !m->nBall ? md__rebuild(m) : MD_OK;
}

MD_API int md_find_slot(const md_model *m, int i, int j)
{
    int lo = 0, hi, W;
    const int *row;
    if (!m || !m->nBall || i < 0 || i >= m->mNum) return -1;
    W = m->nCol;
    row = m->nBall + (size_t)i * W;
    hi = W - 1;
    while (lo <= hi) { /* rows ascend, padding (aNum-1) is the largest id */
        int mid = (lo + hi) / 2;
        if (row[mid] == j) return j == m->aNum - 1 ? -1 : mid;
        if (row[mid] < j) lo = mid + 1; else hi = mid - 1;
    }
    return -1;
}

/* ==========================================================================
   7. Bonds and the crack log
   ========================================================================== */
/* membership mask of a set (NULL set: every element) */
static unsigned char *md__mask(const md_model *m, int n, const int *ids)
{
    unsigned char *k = (unsigned char *)md__calloc((size_t)m->aNum, 1);
    int e;
    if (!k) return NULL;
    if (!ids) memset(k, 1, (size_t)(m->aNum - 1));
    else
        for (e = 0; e < n; e++) k[ids[e]] = 1;
    return k;
}

static md_result md__check_set(md_model *m, int n, const int *ids, const char *fn)
{
    int e;
    if (n < 0 || (n > 0 && !ids)) return md__fail(m, MD_ERR_ARG, "%s: need n >= 0 and an id array", fn);
    for (e = 0; ids && e < n; e++)
        if (!md__valid_id(m, ids[e]))
            return md__fail(m, MD_ERR_ARG, "%s: id %d (entry %d) is not an element (0..%d)", fn, ids[e], e, m->aNum - 2);
    return MD_OK;
}

/* gap Xn of slot s of row i (clump overlap included) */
static md_real md__slot_gap(const md_model *m, int i, size_t s)
{
    int j = m->nBall[s];
    md_real dx = m->aX[j] - m->aX[i], dy = m->aY[j] - m->aY[i], dz = m->aZ[j] - m->aZ[i];
    md_real x = sqrt(dx * dx + dy * dy + dz * dz) - (m->aR[i] + m->aR[j]);
    return m->nClump ? x + m->nClump[s] : x;
}

/* set bFilter of the pairs between two sets (connect: gap <= gap_max) */
static md_result md__bond_sets(md_model *m, int n1, const int *ids1, int n2, const int *ids2,
                               double gap_max, int bond, const char *fn)
{
    unsigned char *in1, *in2;
    md_result r;
    int i, s;
    if (!m) return MD_ERR_ARG;
    if ((r = md__check_set(m, n1, ids1, fn)) != MD_OK || (r = md__check_set(m, n2, ids2, fn)) != MD_OK) return r;
    if (!isfinite(gap_max)) return md__fail(m, MD_ERR_ARG, "%s: gap must be finite", fn);
    if ((r = md__ensure_rows(m)) != MD_OK || (bond && (r = md__ensure_bonds(m)) != MD_OK))
        return md__fail(m, r, "%s: out of memory", fn);
    if (!m->bFilter) return MD_OK; /* nothing bonded, nothing to break */
    in1 = md__mask(m, n1, ids1);
    in2 = md__mask(m, n2, ids2);
    if (!in1 || !in2) { MD_FREE(in1); MD_FREE(in2); return md__fail(m, MD_ERR_NOMEM, "%s: out of memory", fn); }
    for (i = 0; i < m->mNum; i++)
        for (s = 0; s < m->nCol; s++) {
            size_t a = (size_t)i * m->nCol + s;
            int j = m->nBall[a];
            if (j == m->aNum - 1 || !((in1[i] && in2[j]) || (in2[i] && in1[j]))) continue;
            if (bond && md__slot_gap(m, i, a) <= gap_max) m->bFilter[a] = 1;
            if (!bond) m->bFilter[a] = 0;
        }
    MD_FREE(in1); MD_FREE(in2);
    return MD_OK;
}

MD_API md_result md_connect(md_model *m, int n1, const int *ids1, int n2, const int *ids2, double gap)
{
    return md__bond_sets(m, n1, ids1, n2, ids2, gap, 1, "md_connect");
}

MD_API md_result md_connect_all(md_model *m, double gap)
{
    return md__bond_sets(m, 0, NULL, 0, NULL, gap, 1, "md_connect_all");
}

MD_API md_result md_break(md_model *m, int n1, const int *ids1, int n2, const int *ids2)
{
    return md__bond_sets(m, n1, ids1, n2, ids2, 0, 0, "md_break");
}

MD_API int64_t md_bond_count(const md_model *m)
{
    int64_t c = 0;
    int i, s;
    if (!m || !m->bFilter || !m->nBall) return 0;
    for (i = 0; i < m->mNum; i++)
        for (s = 0; s < m->nCol; s++) {
            size_t a = (size_t)i * m->nCol + s;
            int j = m->nBall[a];
            if (m->bFilter[a] && (j >= m->mNum || i < j)) c++;
        }
    return c;
}

/* log the bonds the kernel broke this step, each pair once, in row order, so
   the log is the same with any thread count */
static md_result md__log_cracks(md_model *m)
{
    int i, s, W = m->nCol;
    md_result r = MD_OK;
    for (i = 0; i < m->mNum; i++) {
        if (!m->rowEvent[i]) continue; /* md_step clears rowEvent */
        for (s = 0; s < W; s++) {
            size_t a = (size_t)i * W + s;
            int j = m->nBall[a];
            md_real dx, dy, dz, L, t;
            md_crack *c;
            if (!m->nBreak[a]) continue;
            if (j < m->mNum && j < i) { m->nBreak[a] = 0; continue; }
            if (m->nCrack == m->capCrack) {
                int64_t cap = m->capCrack ? 2 * m->capCrack : 64;
                md_crack *p = (md_crack *)MD_REALLOC(m->cracks, (size_t)cap * sizeof *p);
                if (!p) { r = MD_ERR_NOMEM; m->nBreak[a] = 0; continue; }
                m->cracks = p;
                m->capCrack = cap;
            }
            c = &m->cracks[m->nCrack++];
            dx = m->aX[j] - m->aX[i]; dy = m->aY[j] - m->aY[i]; dz = m->aZ[j] - m->aZ[i];
            L = sqrt(dx * dx + dy * dy + dz * dz);
            t = L > 0 ? (m->aR[i] + 0.5 * (L - m->aR[i] - m->aR[j])) / L : 0;
            c->i = i; c->j = j; c->type = m->nBreak[a]; c->step = m->step;
            c->x = m->aX[i] + t * dx; c->y = m->aY[i] + t * dy; c->z = m->aZ[i] + t * dz;
            m->nBreak[a] = 0;
        }
    }
    return r;
}

/* ==========================================================================
   8. Contact law: linear elastic bonded (the row kernel)
   ========================================================================== */
/* One law, md__law, gives the new state of a slot. Two kernels walk the
   neighbour matrix with it:
   - the reference kernel (md__row_ref) takes every slot of every row, each
     row on its own: the plain reading of MODEL.md 3. Rows i and j compute
     their pair twice and get exact opposites, because every step of the law
     is even or odd under swapping i and j and IEEE rounding is symmetric
     (fl(-a) = -fl(a)).
   - the fast kernel (md__row_pairs, driven from section 9) computes each pair
     once, in the row of its lower id (a wall pair in the active's row), and
     adds the opposite force to the other row's sum, which receives its slots
     in slot order (or writes the mirror slot, summed in slot order later).
     Same operations on the same values in the same order: the same bits.
   A pair's heats and the work of explicit moves on it are booked to the row
   that owns the pair (the lower id, or the active of a wall pair) in both
   kernels, so per-element accounts do not depend on the thread count. */

/* The arrays the law reads and writes, copied out of the model into a local
   once per pass: a local copy cannot be aliased by the kernel's stores (a
   store to cFilter, a char, could alias any field of *m and force reloads). */
typedef struct md__hot {
    const md_real *aX, *aY, *aZ, *aR, *aKN, *aKS, *aMUp, *aBF, *aFS0;
    const md_real *aDX, *aDY, *aDZ, *aMX, *aMY, *aMZ, *nBondRate, *nClump;
    const int *nBall;
    const unsigned char *nMirror;
    md_real *nFnX, *nFnY, *nFnZ, *nFsX, *nFsY, *nFsZ;
    unsigned char *cFilter, *tFilter, *bFilter, *nBreak;
    md_real *fX, *fY, *fZ; /* mAX..: the fast kernel's force sums, see md_step */
    unsigned char *rowEvent;
    md_real dSide;
    int mNum, W;
} md__hot;

MD__INLINE md__hot md__hot_of(md_model *m)
{
    md__hot h;
    h.aX = m->aX; h.aY = m->aY; h.aZ = m->aZ; h.aR = m->aR; h.aKN = m->aKN; h.aKS = m->aKS;
    h.aMUp = m->aMUp; h.aBF = m->aBF; h.aFS0 = m->aFS0;
    h.aDX = m->aDX; h.aDY = m->aDY; h.aDZ = m->aDZ; h.aMX = m->aMX; h.aMY = m->aMY; h.aMZ = m->aMZ;
    h.nBondRate = m->nBondRate; h.nClump = m->nClump; h.nBall = m->nBall; h.nMirror = m->nMirror;
    h.nFnX = m->nFnX; h.nFnY = m->nFnY; h.nFnZ = m->nFnZ;
    h.nFsX = m->nFsX; h.nFsY = m->nFsY; h.nFsZ = m->nFsZ;
    h.cFilter = m->cFilter; h.tFilter = m->tFilter; h.bFilter = m->bFilter; h.nBreak = m->nBreak;
    h.fX = m->mAX; h.fY = m->mAY; h.fZ = m->mAZ; h.rowEvent = m->rowEvent;
    h.dSide = (md_real)m->dSide; h.mNum = m->mNum; h.W = m->nCol;
    return h;
}

/* the row element's own values, read once per row */
typedef struct md__self {
    md_real x, y, z, r, kn, ks, mu, bf, fs0, dx, dy, dz, mx, my, mz;
} md__self;

MD__INLINE md__self md__self_of(const md__hot *h, int i)
{
    md__self e;
    e.x = h->aX[i]; e.y = h->aY[i]; e.z = h->aZ[i]; e.r = h->aR[i];
    e.kn = h->aKN[i]; e.ks = h->aKS[i]; e.mu = h->aMUp[i]; e.bf = h->aBF[i]; e.fs0 = h->aFS0[i];
    e.dx = h->aDX[i]; e.dy = h->aDY[i]; e.dz = h->aDZ[i];
    e.mx = h->aMX[i]; e.my = h->aMY[i]; e.mz = h->aMZ[i];
    return e;
}

/* the new state of a slot, seen from the row element */
typedef struct md__slot_new {
    md_real Fn, nx, ny, nz;  /* normal force Fn along the unit normal n (to j) */
    md_real tx, ty, tz;      /* shear force */
    int bonded, brk;         /* bond after the step; crack type of this step or 0 */
} md__slot_new;

/* what a row books: its contact force, and the heats and move work of the
   pairs it owns */
typedef struct md__row_acc {
    md_real fx, fy, fz;
    md_real heat_friction, heat_tensile, heat_shear, work;
    int events;
} md__row_acc;

/* Heat of a bond breaking in this step: the energy it held at the start of
   the step, plus the work done on it during the step (trapezoid of its old
   force and the force it still transmits, over the full relative
   displacement, explicit moves included), less the energy it keeps. The
   integrator and the move work use the same trapezoid, so the budget closes
   across cracks as it does in an ordinary step. */
MD__INLINE md_real md__break_heat(const md__hot *h, const md__self *me, size_t a, int j, md_real Kn, md_real Ks,
                                  md_real Fn, md_real nx, md_real ny, md_real nz,
                                  md_real tx, md_real ty, md_real tz, const int SHEAR)
{
    const md_real fx0 = h->nFnX[a], fy0 = h->nFnY[a], fz0 = h->nFnZ[a];
    const md_real sx0 = SHEAR ? h->nFsX[a] : 0, sy0 = SHEAR ? h->nFsY[a] : 0, sz0 = SHEAR ? h->nFsZ[a] : 0;
    const md_real ux = h->aDX[j] - me->dx, uy = h->aDY[j] - me->dy, uz = h->aDZ[j] - me->dz;
    md_real e_old = 0, e_new = 0, w;
    if (Kn > 0) { e_old += (md_real)0.5 * (fx0 * fx0 + fy0 * fy0 + fz0 * fz0) / Kn; e_new += (md_real)0.5 * Fn * Fn / Kn; }
    if (Ks > 0) {
        e_old += (md_real)0.5 * (sx0 * sx0 + sy0 * sy0 + sz0 * sz0) / Ks;
        e_new += (md_real)0.5 * (tx * tx + ty * ty + tz * tz) / Ks;
    }
    w = (md_real)0.5 * ((fx0 + sx0 + Fn * nx + tx) * ux + (fy0 + sy0 + Fn * ny + ty) * uy + (fz0 + sz0 + Fn * nz + tz) * uz);
    return e_old + w - e_new;
}

/* The flags of the kernels are compile-time constants at every call, so each
   combination compiles to its own loop without the unused parts:
     BOND  bond arrays exist          SHEAR  tangential springs on
     CLUMP clump overlaps exist       MOVED  something was moved explicitly
   The law for slot a (neighbour j) of the row element me, on the state stored
   in slot a. OWN: this row books the pair's heats and work. Branches are on
   rare events (sliding, breaking), so the common contact is straight code. */
MD__INLINE int md__law(const md__hot *h, const md__self *me, size_t a, const int OWN,
                       md__slot_new *o, md__row_acc *acc,
                       const int BOND, const int SHEAR, const int CLUMP, const int MOVED)
{
    const int j = h->nBall[a];
    const md_real dx = h->aX[j] - me->x, dy = h->aY[j] - me->y, dz = h->aZ[j] - me->z;
    const md_real d2 = dx * dx + dy * dy + dz * dz, rsum = me->r + h->aR[j];
    const int bonded0 = BOND ? h->bFilter[a] : 0;
    md_real Fn = 0, nx = 0, ny = 0, nz = 0, tx = 0, ty = 0, tz = 0;
    int bonded = bonded0, brk = 0, act = 0;
    /* a gap for sure (d^2 above rsum^2 by far more than rounding): no force,
       no square root; otherwise the exact test on Xn */
    if (bonded0 || CLUMP || !(d2 > rsum * rsum * (1 + (md_real)1e-9))) {
        const md_real L = sqrt(d2), inv = L > 0 ? 1 / L : 0;
        const md_real gap = L - rsum, Xn = CLUMP ? gap + h->nClump[a] : gap;
        const int comp = Xn < -MD__COMPRESSION_EPS;
        act = comp || bonded0;
        if (act) {
            const md_real knj = h->aKN[j], kns = me->kn + knj;
            const md_real Kn = kns > 0 ? me->kn * knj / kns : 0;
            md_real ox = 0, oy = 0, oz = 0, ux = 0, uy = 0, uz = 0, Ks = 0;
            nx = dx * inv; ny = dy * inv; nz = dz * inv;
            Fn = Kn * Xn;
            if (SHEAR) {
                const md_real ksj = h->aKS[j], kss = me->ks + ksj;
                md_real p, un;
                Ks = kss > 0 ? me->ks * ksj / kss : 0;
                /* old shear force turned into the present contact plane */
                ox = h->nFsX[a]; oy = h->nFsY[a]; oz = h->nFsZ[a];
                p = ox * nx + oy * ny + oz * nz;
                ox -= p * nx; oy -= p * ny; oz -= p * nz;
                /* tangential part of j's displacement relative to i in this step */
                ux = h->aDX[j] - me->dx; uy = h->aDY[j] - me->dy; uz = h->aDZ[j] - me->dz;
                un = ux * nx + uy * ny + uz * nz;
                ux -= un * nx; uy -= un * ny; uz -= un * nz;
                tx = ox + Ks * ux; ty = oy + Ks * uy; tz = oz + Ks * uz;
            }
            if (BOND && bonded) {
                const md_real rate = h->nBondRate[a];
                const md_real Fb = md__minr(me->bf, h->aBF[j]) * rate;
                const md_real t2 = tx * tx + ty * ty + tz * tz;
                if (Fn >= Fb || gap > h->dSide) { /* tensile crack: it lets go of everything */
                    Fn = 0; tx = ty = tz = 0;
                    brk = MD_CRACK_TENSILE;
                } else if (SHEAR) {
                    const md_real fric = comp ? -md__minr(me->mu, h->aMUp[j]) * Fn : 0;
                    const md_real cap = md__minr(me->fs0, h->aFS0[j]) * rate + fric;
                    if (t2 > cap * cap) { /* shear crack: keeps only the frictional part */
                        const md_real keep = comp ? fric / sqrt(t2) : 0;
                        if (!comp) Fn = 0;
                        tx *= keep; ty *= keep; tz *= keep;
                        brk = MD_CRACK_SHEAR;
                    }
                }
                if (brk) {
                    bonded = 0;
                    acc->events++;
                    if (OWN) {
                        const md_real e = md__break_heat(h, me, a, j, Kn, Ks, Fn, nx, ny, nz, tx, ty, tz, SHEAR);
                        if (brk == MD_CRACK_TENSILE) acc->heat_tensile += e;
                        else acc->heat_shear += e;
                    }
                }
            } else if (SHEAR) { /* Coulomb sliding (here comp holds) */
                const md_real cap = -md__minr(me->mu, h->aMUp[j]) * Fn;
                const md_real t2 = tx * tx + ty * ty + tz * tz;
                if (t2 > cap * cap) {
                    const md_real k = cap / sqrt(t2);
                    tx *= k; ty *= k; tz *= k;
                    /* heat = work put into the spring - change of its energy */
                    if (OWN && Ks > 0)
                        acc->heat_friction += (md_real)0.5 * ((ox + tx) * ux + (oy + ty) * uy + (oz + tz) * uz) -
                                              (md_real)0.5 * (tx * tx + ty * ty + tz * tz - ox * ox - oy * oy - oz * oz) / Ks;
                }
            }
        }
    }
    if (MOVED && OWN) {
        /* work of explicit moves on the pair: trapezoid of old and new force on i */
        const md_real mxr = h->aMX[j] - me->mx, myr = h->aMY[j] - me->my, mzr = h->aMZ[j] - me->mz;
        md_real gx = h->nFnX[a] + Fn * nx, gy = h->nFnY[a] + Fn * ny, gz = h->nFnZ[a] + Fn * nz;
        if (SHEAR) { gx += h->nFsX[a] + tx; gy += h->nFsY[a] + ty; gz += h->nFsZ[a] + tz; }
        acc->work += (md_real)0.5 * (gx * mxr + gy * myr + gz * mzr);
    }
    o->Fn = Fn; o->nx = nx; o->ny = ny; o->nz = nz;
    o->tx = tx; o->ty = ty; o->tz = tz;
    o->bonded = bonded; o->brk = brk;
    return act;
}

/* was the slot's stored state all zero (then so is its mirror's)? The bits
   are or-ed, so the test is one branch; the shift drops the sign of -0. */
MD__INLINE uint64_t md__bits(md_real x)
{
    double d = (double)x;
    uint64_t u;
    memcpy(&u, &d, sizeof u);
    return u;
}

MD__INLINE int md__slot_idle(const md__hot *h, size_t a, const int SHEAR)
{
    uint64_t u = md__bits(h->nFnX[a]) | md__bits(h->nFnY[a]) | md__bits(h->nFnZ[a]);
    if (SHEAR) u |= md__bits(h->nFsX[a]) | md__bits(h->nFsY[a]) | md__bits(h->nFsZ[a]);
    return (u << 1) == 0;
}

/* store the new state in slot a, as seen from the row element (sg = 1) or
   from the neighbour (sg = -1: the mirror slot; negation is exact) */
MD__INLINE void md__slot_store(const md__hot *h, size_t a, const md__slot_new *o, const md_real sg,
                               const int BOND, const int SHEAR)
{
    h->nFnX[a] = sg * (o->Fn * o->nx); h->nFnY[a] = sg * (o->Fn * o->ny); h->nFnZ[a] = sg * (o->Fn * o->nz);
    if (SHEAR) { h->nFsX[a] = sg * o->tx; h->nFsY[a] = sg * o->ty; h->nFsZ[a] = sg * o->tz; }
    h->cFilter[a] = (unsigned char)(o->Fn < 0);
    h->tFilter[a] = (unsigned char)(o->bonded && o->Fn > 0);
    if (BOND) {
        h->bFilter[a] = (unsigned char)o->bonded;
        if (o->brk && sg > 0) h->nBreak[a] = (unsigned char)o->brk; /* logged from this row */
    }
}

/* the reference kernel: every slot through the law, in slot order; the row
   owns a slot when j is a wall or j > i */
MD__INLINE void md__row_ref(const md__hot *h, int i, md__row_acc *acc,
                            const int BOND, const int SHEAR, const int CLUMP, const int MOVED)
{
    const size_t base = (size_t)i * h->W;
    const md__self me = md__self_of(h, i);
    int s;
    memset(acc, 0, sizeof *acc);
    for (s = 0; s < h->W; s++) {
        const size_t a = base + s;
        const int j = h->nBall[a];
        md__slot_new o;
        if (j > i) md__law(h, &me, a, 1, &o, acc, BOND, SHEAR, CLUMP, MOVED);
        else md__law(h, &me, a, 0, &o, acc, BOND, SHEAR, CLUMP, MOVED);
        md__slot_store(h, a, &o, 1, BOND, SHEAR);
        acc->fx += o.Fn * o.nx + o.tx;
        acc->fy += o.Fn * o.ny + o.ty;
        acc->fz += o.Fn * o.nz + o.tz;
    }
}

/* flag row j as part of a crack this step; rows of two threads may flag the
   same j, so the store is atomic (an integer, once per crack) */
MD__INLINE void md__mark_event(unsigned char *rowEvent, int j)
{
#ifdef _OPENMP
#pragma omp atomic write
#endif
    rowEvent[j] = 1;
}

/* Does row j's force collect in fX[j] as its pairs are computed? Yes when
   all of its lower neighbours are rows of the same block [k0, k1): they run
   before j, in ascending order, so fX[j] receives their forces in slot order.
   Otherwise (a neighbour in another thread's block) j is summed from its
   slots after the barrier, and its pairs write its mirror slots at once. */
MD__INLINE int md__direct(const md__hot *h, int j, int k0, int k1)
{
    return j < k1 && h->nBall[(size_t)j * h->W] >= k0;
}

/* Fast kernel: the pairs row i owns (its slots with j > i, a suffix of the
   ascending row), written to slot (i, s). The force on i adds to acc, which
   starts from fX[i] (what lower rows sent); the opposite force goes to fX[j],
   or, for a j summed later, into the mirror slot (j, nMirror). Mirror slots
   of direct rows are written once per md_step call (md__mirror_sync); a
   breaking bond clears its mirror's bFilter at once, since a rebuild reads
   it. No two rows write the same slot or sum. A slot that stays without
   force (a gap, before and after) writes nothing and adds nothing. */
MD__INLINE void md__row_pairs(const md__hot *h, int i, int k0, int k1, md__row_acc *acc,
                              const int BOND, const int SHEAR, const int CLUMP, const int MOVED)
{
    const int W = h->W;
    const size_t base = (size_t)i * W;
    const md__self me = md__self_of(h, i);
    int s;
    memset(acc, 0, sizeof *acc);
    acc->fx = h->fX[i]; acc->fy = h->fY[i]; acc->fz = h->fZ[i];
    for (s = md__lower_bound(h->nBall + base, W, i); s < W; s++) {
        const size_t a = base + s;
        const int j = h->nBall[a];
        md__slot_new o;
        md_real cx, cy, cz;
        if (!md__law(h, &me, a, 1, &o, acc, BOND, SHEAR, CLUMP, MOVED) && md__slot_idle(h, a, SHEAR)) continue;
        md__slot_store(h, a, &o, 1, BOND, SHEAR);
        cx = o.Fn * o.nx + o.tx; cy = o.Fn * o.ny + o.ty; cz = o.Fn * o.nz + o.tz;
        acc->fx += cx; acc->fy += cy; acc->fz += cz;
        if (j < h->mNum) {
            const int direct = md__direct(h, j, k0, k1);
            if (direct) { h->fX[j] -= cx; h->fY[j] -= cy; h->fZ[j] -= cz; }
            if (!direct || (BOND && o.brk)) {
                const size_t jb = (size_t)j * W;
                const int t = h->nMirror ? h->nMirror[a] : md__lower_bound(h->nBall + jb, W, i);
                md__slot_store(h, jb + t, &o, -1, BOND, SHEAR);
            }
            if (BOND && o.brk) md__mark_event(h->rowEvent, j); /* j waits for the crack log too */
        }
    }
}

/* Fast kernel, rows summed after the barrier: the force from the slots, in
   slot order (the reference kernel's additions, in its order) */
MD__INLINE void md__row_sum(const md__hot *h, int i, md__row_acc *acc, const int SHEAR)
{
    const int W = h->W;
    const size_t base = (size_t)i * W;
    md_real fx = 0, fy = 0, fz = 0;
    int s;
    for (s = 0; s < W; s++) {
        const size_t a = base + s;
        if (SHEAR) {
            fx += h->nFnX[a] + h->nFsX[a];
            fy += h->nFnY[a] + h->nFsY[a];
            fz += h->nFnZ[a] + h->nFsZ[a];
        } else {
            fx += h->nFnX[a]; fy += h->nFnY[a]; fz += h->nFnZ[a];
        }
    }
    acc->fx = fx; acc->fy = fy; acc->fz = fz;
}

/* ==========================================================================
   9. Stepping: damping, velocity Verlet, time step, balance
   ========================================================================== */
/* the heats and move work row i owns, into its element's accounts */
MD__INLINE void md__row_book(md_model *m, int i, const md__row_acc *acc, const int MOVED)
{
    if (m->track_energy) { /* adding 0 changes nothing: skip the rare heats' memory */
        if (acc->heat_friction != 0) m->mHeat[MD_HEAT_FRICTION][i] += acc->heat_friction;
        if (acc->heat_tensile != 0) m->mHeat[MD_HEAT_TENSILE][i] += acc->heat_tensile;
        if (acc->heat_shear != 0) m->mHeat[MD_HEAT_SHEAR][i] += acc->heat_shear;
        if (MOVED) /* body force against an explicit move of this element */
            m->mWork[i] += acc->work - (m->mGX[i] * m->aMX[i] + m->mGY[i] * m->aMY[i] + m->mGZ[i] * m->aMZ[i]);
    }
    if (acc->events) md__mark_event(m->rowEvent, i);
}

/* End of row i's step from its contact force f: new acceleration (the
   damping force was taken at the start of the step, md__position_pass), the
   second half of the velocity update, fixed DOF. */
MD__INLINE void md__row_finish(md_model *m, int i, const md__row_acc *f, const md_real dt, const int damp)
{
    const md_real im = m->mM[i] > 0 ? 1 / m->mM[i] : 0;
    const unsigned char fix = m->mFix[i];
    const md_real vfx = damp ? m->mVFX[i] : 0, vfy = damp ? m->mVFY[i] : 0, vfz = damp ? m->mVFZ[i] : 0;
    md_real ax = (f->fx + vfx + m->mGX[i]) * im;
    md_real ay = (f->fy + vfy + m->mGY[i]) * im;
    md_real az = (f->fz + vfz + m->mGZ[i]) * im;
    if (fix & 1) ax = 0;
    if (fix & 2) ay = 0;
    if (fix & 4) az = 0;
    m->mVX[i] = (fix & 1) ? 0 : m->mVX[i] + (md_real)0.5 * dt * ax;
    m->mVY[i] = (fix & 2) ? 0 : m->mVY[i] + (md_real)0.5 * dt * ay;
    m->mVZ[i] = (fix & 4) ? 0 : m->mVZ[i] + (md_real)0.5 * dt * az;
    m->mAX[i] = ax; m->mAY[i] = ay; m->mAZ[i] = az;
}

/* First half of velocity Verlet for active i's free DOF: x += v dt + a dt^2/2
   and v += a dt / 2, with the damping force of the velocity at the start of
   the step (and its heat, trapezoid over the integrated displacement). mAX..
   are cleared: during the force pass they collect the fast kernel's forces.
   MOVES: add the explicit moves aMX.. to the step displacement (else they are
   zero). Returns the squared displacement since the last neighbour build. */
MD__INLINE md_real md__advance(md_model *m, int i, const int damp, const int MOVES)
{
    const md_real dt = (md_real)m->dT, hdt = (md_real)0.5 * dt;
    const unsigned char fix = m->mFix[i];
    const md_real dx = (fix & 1) ? 0 : (m->mVX[i] + (md_real)0.5 * m->mAX[i] * dt) * dt;
    const md_real dy = (fix & 2) ? 0 : (m->mVY[i] + (md_real)0.5 * m->mAY[i] * dt) * dt;
    const md_real dz = (fix & 4) ? 0 : (m->mVZ[i] + (md_real)0.5 * m->mAZ[i] * dt) * dt;
    const md_real mx = MOVES ? m->aMX[i] : 0, my = MOVES ? m->aMY[i] : 0, mz = MOVES ? m->aMZ[i] : 0;
    md_real ex, ey, ez;
    if (damp) {
        const md_real vfx = -m->mVis[i] * m->mVX[i], vfy = -m->mVis[i] * m->mVY[i], vfz = -m->mVis[i] * m->mVZ[i];
        if (m->track_energy)
            m->mHeat[MD_HEAT_VISCOUS][i] -= (md_real)0.5 *
                ((m->mVFX[i] + vfx) * dx + (m->mVFY[i] + vfy) * dy + (m->mVFZ[i] + vfz) * dz);
        m->mVFX[i] = vfx; m->mVFY[i] = vfy; m->mVFZ[i] = vfz;
    }
    m->mVX[i] = (fix & 1) ? 0 : m->mVX[i] + hdt * m->mAX[i];
    m->mVY[i] = (fix & 2) ? 0 : m->mVY[i] + hdt * m->mAY[i];
    m->mVZ[i] = (fix & 4) ? 0 : m->mVZ[i] + hdt * m->mAZ[i];
    m->mAX[i] = m->mAY[i] = m->mAZ[i] = 0;
    m->aX[i] += dx; m->aY[i] += dy; m->aZ[i] += dz;
    m->aDX[i] = mx + dx; m->aDY[i] = my + dy; m->aDZ[i] = mz + dz;
    if (m->track_energy)
        m->mEgrav[i] -= m->mGX[i] * m->aDX[i] + m->mGY[i] * m->aDY[i] + m->mGZ[i] * m->aDZ[i];
    ex = m->aX[i] - m->aX0[i]; ey = m->aY[i] - m->aY0[i]; ez = m->aZ[i] - m->aZ0[i];
    return ex * ex + ey * ey + ez * ez;
}

static int md__team_size(void)
{
#ifdef _OPENMP
    return omp_get_num_threads();
#else
    return 1;
#endif
}

/* The fast force pass, per thread. Each thread takes a fixed block of rows
   [k0, k1) (a static schedule written out, because the block's first row is
   needed) and runs it in ascending order: row i computes the pairs it owns,
   then, if all its lower neighbours lie in the block (done before it), sums
   and finishes at once while the row is in cache. Rows with a neighbour in
   an earlier block wait for the barrier (md__fast_waiting). Which rows wait
   changes with the thread count; what they compute does not. */
/* ADVANCE (not on the last step of an md_step call): a finished row starts
   the next step at once (md__advance), while its data is in cache. That is
   safe because no pair with i is computed after i's row is finished: lower
   neighbours came before (same block), higher ones in i's own row, and rows
   of other blocks only pair with waiting rows. Rows in a crack (rowEvent)
   wait until the crack log has read their positions. *d2 gets the largest
   squared drift of the rows advanced. */
MD__INLINE int md__fast_own(md_model *m, const md__hot *h, int k0, int k1, const int damp, const int advance,
                            md_real *d2, const int B, const int S, const int C, const int M)
{
    const md_real dt = (md_real)m->dT;
    int i, events = 0;
    for (i = k0; i < k1; i++) {
        md__row_acc acc;
        md__row_pairs(h, i, k0, k1, &acc, B, S, C, M);
        md__row_book(m, i, &acc, M);
        events += acc.events;
        if (md__direct(h, i, k0, k1)) {
            md__row_finish(m, i, &acc, dt, damp);
            if (advance && !m->rowEvent[i]) {
                const md_real e = md__advance(m, i, damp, 0);
                if (e > *d2) *d2 = e;
            }
        }
    }
    return events;
}

MD__INLINE void md__fast_waiting(md_model *m, const md__hot *h, int k0, int k1, const int damp, const int advance,
                                 md_real *d2, const int S)
{
    const md_real dt = (md_real)m->dT;
    int i;
    for (i = k0; i < k1; i++)
        if (!md__direct(h, i, k0, k1)) {
            md__row_acc acc;
            md__row_sum(h, i, &acc, S);
            md__row_finish(m, i, &acc, dt, damp);
            if (advance && !m->rowEvent[i]) {
                const md_real e = md__advance(m, i, damp, 0);
                if (e > *d2) *d2 = e;
            }
        }
}

/* the reference pass: rows independent, each computes all of its slots */
MD__INLINE int md__ref_row(md_model *m, int i, const int damp,
                           const int B, const int S, const int C, const int M)
{
    const md__hot h = md__hot_of(m);
    md__row_acc acc;
    md__row_ref(&h, i, &acc, B, S, C, M);
    md__row_book(m, i, &acc, M);
    md__row_finish(m, i, &acc, (md_real)m->dT, damp);
    return acc.events;
}

/* One instance of each pass per feature combination. These are macros, not
   functions, because OpenMP outlines a parallel region before inlining: the
   flags must be literals inside the region to specialise its code. */
#ifdef _OPENMP
#define MD__OMP_PARALLEL_SUM(v) MD__PRAGMA(omp parallel reduction(+ : v))
#define MD__OMP_BARRIER MD__PRAGMA(omp barrier)
#define MD__OMP_CRITICAL_MAX(v, x) MD__PRAGMA(omp critical(md__max)) if ((x) > (v)) (v) = (x);
#else
#define MD__OMP_PARALLEL_SUM(v)
#define MD__OMP_BARRIER
#define MD__OMP_CRITICAL_MAX(v, x) if ((x) > (v)) (v) = (x);
#endif
#define MD__FORCE_CASE(k, B, S, C, M)                                                        \
    case k:                                                                                  \
        if (ref) {                                                                           \
            MD__OMP_FOR_SUM(events)                                                          \
            for (i = 0; i < m->mNum; i++) events += md__ref_row(m, i, damp, B, S, C, M);     \
        } else {                                                                             \
            MD__OMP_PARALLEL_SUM(events)                                                     \
            {                                                                                \
                const md__hot h = md__hot_of(m); /* per thread: a local, never aliased */    \
                const int T = md__team_size(), t = md__thread_id();                          \
                const int k0 = (int)((int64_t)h.mNum * t / T);                               \
                const int k1 = (int)((int64_t)h.mNum * (t + 1) / T);                         \
                md_real d2 = 0;                                                              \
                events += md__fast_own(m, &h, k0, k1, damp, advance, &d2, B, S, C, M);       \
                MD__OMP_BARRIER                                                              \
                md__fast_waiting(m, &h, k0, k1, damp, advance, &d2, S);                      \
                MD__OMP_CRITICAL_MAX(maxd2, d2)                                              \
            }                                                                                \
        }                                                                                    \
        break;

/* the force pass over all rows; returns the number of slots whose bond
   broke. advance: the fast kernel starts the next step in each finished row
   (the reference kernel never does), *maxd2 gets their largest drift. */
static int md__force_pass(md_model *m, int damp, int advance, md_real *maxd2_out)
{
    md_real maxd2 = 0;
    const int variant = (m->bFilter ? 8 : 0) | (m->nFsX ? 4 : 0) | (m->nClump ? 2 : 0) | (m->anyMoved ? 1 : 0);
    const int ref = m->reference_kernel;
    int i, events = 0;
    switch (variant) {
    MD__FORCE_CASE(0, 0, 0, 0, 0) MD__FORCE_CASE(1, 0, 0, 0, 1)
    MD__FORCE_CASE(2, 0, 0, 1, 0) MD__FORCE_CASE(3, 0, 0, 1, 1)
    MD__FORCE_CASE(4, 0, 1, 0, 0) MD__FORCE_CASE(5, 0, 1, 0, 1)
    MD__FORCE_CASE(6, 0, 1, 1, 0) MD__FORCE_CASE(7, 0, 1, 1, 1)
    MD__FORCE_CASE(8, 1, 0, 0, 0) MD__FORCE_CASE(9, 1, 0, 0, 1)
    MD__FORCE_CASE(10, 1, 0, 1, 0) MD__FORCE_CASE(11, 1, 0, 1, 1)
    MD__FORCE_CASE(12, 1, 1, 0, 0) MD__FORCE_CASE(13, 1, 1, 0, 1)
    MD__FORCE_CASE(14, 1, 1, 1, 0) MD__FORCE_CASE(15, 1, 1, 1, 1)
    default: break;
    }
    *maxd2_out = maxd2;
    return events;
}
#undef MD__FORCE_CASE

/* the first half of the step for every active (and moved walls); returns
   the largest squared displacement since the last neighbour build */
static md_real md__position_pass(md_model *m, int damp)
{
    md_real maxd2 = 0;
    int i;
    MD__OMP_FOR_MAX(maxd2)
    for (i = 0; i < m->mNum; i++) {
        const md_real d2 = md__advance(m, i, damp, 1);
        if (d2 > maxd2) maxd2 = d2;
    }
    if (m->anyMoved) /* moved walls: their step displacement and drift */
        for (i = m->mNum; i < m->aNum - 1; i++) {
            md_real ex = m->aX[i] - m->aX0[i], ey = m->aY[i] - m->aY0[i], ez = m->aZ[i] - m->aZ0[i];
            md_real d2 = ex * ex + ey * ey + ez * ez;
            m->aDX[i] = m->aMX[i]; m->aDY[i] = m->aMY[i]; m->aDZ[i] = m->aMZ[i];
            if (d2 > maxd2) maxd2 = d2;
        }
    return maxd2;
}

/* the damping force arrays, at the first step with damping (a scene without
   damping saves 24 bytes per element); no damping before means zero force */
static md_result md__alloc_damping(md_model *m)
{
    md_real *p[3];
    int k;
    for (k = 0; k < 3; k++) p[k] = (md_real *)md__alloc((size_t)m->capM, sizeof(md_real));
    if (!p[0] || !p[1] || !p[2]) { for (k = 0; k < 3; k++) MD_FREE(p[k]); return MD_ERR_NOMEM; }
    for (k = 0; k < 3; k++) memset(p[k], 0, (size_t)m->mNum * sizeof(md_real));
    m->mVFX = p[0]; m->mVFY = p[1]; m->mVFZ = p[2];
    return MD_OK;
}

/* Write every mirror slot from its owner's slot (negated forces, same
   flags): the fast kernel leaves most mirrors for this, once per md_step
   call, so the model between calls holds both rows exactly (MODEL.md 2). */
static void md__mirror_sync(md_model *m)
{
    const int W = m->nCol;
    int i;
    if (!m->nBall) return;
    MD__OMP_FOR
    for (i = 0; i < m->mNum; i++) {
        const size_t base = (size_t)i * W;
        int s;
        for (s = md__lower_bound(m->nBall + base, W, i); s < W; s++) {
            const size_t a = base + s;
            const int j = m->nBall[a];
            size_t b;
            if (j >= m->mNum) continue;
            b = (size_t)j * W + (m->nMirror ? m->nMirror[a] : md__lower_bound(m->nBall + (size_t)j * W, W, i));
            m->nFnX[b] = -m->nFnX[a]; m->nFnY[b] = -m->nFnY[a]; m->nFnZ[b] = -m->nFnZ[a];
            if (m->nFsX) { m->nFsX[b] = -m->nFsX[a]; m->nFsY[b] = -m->nFsY[a]; m->nFsZ[b] = -m->nFsZ[a]; }
            m->cFilter[b] = m->cFilter[a];
            m->tFilter[b] = m->tFilter[a];
            if (m->bFilter) m->bFilter[b] = m->bFilter[a];
        }
    }
}

/* after a fast pass that advanced: the rows it held back (rowEvent: in a
   crack) start the next step now; returns the largest drift of all rows */
static md_real md__advance_rest(md_model *m, int damp, md_real maxd2)
{
    int i;
    if (m->bFilter)
        for (i = 0; i < m->mNum; i++)
            if (m->rowEvent[i]) {
                const md_real d2 = md__advance(m, i, damp, 0);
                if (d2 > maxd2) maxd2 = d2;
                m->rowEvent[i] = 0;
            }
    return maxd2;
}

static void md__clear_events(md_model *m)
{
    if (m->bFilter) memset(m->rowEvent, 0, (size_t)m->mNum);
}

static void md__clear_moves(md_model *m)
{
    size_t n = (size_t)m->aNum * sizeof(md_real);
    int e;
    memset(m->aMX, 0, n); memset(m->aMY, 0, n); memset(m->aMZ, 0, n);
    for (e = m->mNum; e < m->aNum; e++) m->aDX[e] = m->aDY[e] = m->aDZ[e] = 0;
    m->anyMoved = 0;
}

MD_API md_result md_step(md_model *m, int64_t n)
{
    int64_t k;
    int i, damp = 0;
    md_real maxd2;
    md_result r;
    if (!m) return MD_ERR_ARG;
    if (n < 0) return md__fail(m, MD_ERR_ARG, "md_step: negative step count %lld", (long long)n);
    if (!(m->dT > 0) || !isfinite(m->dT))
        return md__fail(m, MD_ERR_STATE, "md_step: time step dT = %g; set it (md_set_standard_dt)", m->dT);
    if (!(m->dSide > 0) && m->mNum > 0)
        return md__fail(m, MD_ERR_STATE, "md_step: search margin dSide = %g must be > 0", m->dSide);
    if ((r = md__ensure_rows(m)) != MD_OK)
        return md__fail(m, r, "md_step: out of memory building nBall");
    for (i = 0; i < m->mNum && !damp; i++) damp = m->mVis[i] != 0;
    if (damp && !m->mVFX && (r = md__alloc_damping(m)) != MD_OK)
        return md__fail(m, r, "md_step: out of memory for the damping force arrays");
    /* Each step: the first half of Verlet (md__position_pass, or, after the
       first step of a call, done row by row inside the fast force pass), a
       rebuild if elements drifted more than dSide / 2, the force pass with
       the second half, the crack log. */
    maxd2 = n > 0 ? md__position_pass(m, damp) : 0;
    for (k = 0; k < n && r == MD_OK; k++) {
        const int advance = !m->reference_kernel && k + 1 < n;
        md_real adv2 = 0;
        int events;
        if (m->rebuild_every_step || 4 * maxd2 > (md_real)(m->dSide * m->dSide)) {
            if ((r = md__rebuild(m)) != MD_OK) {
                r = md__fail(m, r, "md_step: out of memory rebuilding nBall");
                break; /* positions moved, forces not: the model is mid-step */
            }
        }
        events = md__force_pass(m, damp, advance, &adv2);
        if (events > 0 && md__log_cracks(m) != MD_OK)
            r = md__fail(m, MD_ERR_NOMEM, "md_step: out of memory for the crack log (cracks lost)");
        if (m->anyMoved) md__clear_moves(m);
        if (advance) maxd2 = md__advance_rest(m, damp, adv2);
        else {
            md__clear_events(m);
            if (k + 1 < n) maxd2 = md__position_pass(m, damp);
        }
        m->step++;
        m->time += m->dT;
    }
    if (n > 0 && !m->reference_kernel) md__mirror_sync(m);
    return r;
}

MD_API double md_element_period(const md_model *m, int i)
{
    double kn, ks;
    if (!m || i < 0 || i >= m->mNum) return 0;
    kn = m->aKN[i]; ks = m->aKS[i];
    return 2.0 * MD__PI * sqrt(2.0 * m->mM[i] / sqrt(kn * kn + ks * ks));
}

MD_API double md_standard_dt(const md_model *m)
{
    double t = 0, p, e;
    int i;
    if (!m) return 0;
    for (i = 0; i < m->mNum; i++) {
        double ti = md_element_period(m, i);
        if (ti > 0 && (t == 0 || ti < t)) t = ti;
    }
    if (!(t > 0)) return 0;
    t /= 50.0;
    e = pow(10.0, floor(log10(t)));
    p = floor(t / e * (1 + 1e-12)); /* one significant digit, rounded down */
    return p * e;
}

MD_API md_result md_set_standard_dt(md_model *m)
{
    double dt = md_standard_dt(m);
    if (!m) return MD_ERR_ARG;
    if (!(dt > 0)) return md__fail(m, MD_ERR_STATE, "md_set_standard_dt: no active element with mass and stiffness");
    m->dT = dt;
    return MD_OK;
}

MD_API int64_t md_standard_balance_steps(const md_model *m, double x)
{
    double lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0}, rsum = 0, side = 0;
    int e, k, n;
    if (!m || m->aNum < 2) return 0;
    n = m->aNum - 1;
    for (e = 0; e < n; e++) {
        double p[3];
        p[0] = m->aX[e]; p[1] = m->aY[e]; p[2] = m->aZ[e];
        for (k = 0; k < 3; k++) {
            if (e == 0 || p[k] < lo[k]) lo[k] = p[k];
            if (e == 0 || p[k] > hi[k]) hi[k] = p[k];
        }
        rsum += m->aR[e];
    }
    for (k = 0; k < 3; k++) if (hi[k] - lo[k] > side) side = hi[k] - lo[k];
    /* packNum: elements along the longest side */
    return (int64_t)ceil(x * 50.0 * (side / (2.0 * rsum / n) + 1.0));
}

MD_API md_result md_balance_standard(md_model *m, double x)
{
    if (!m || !(x >= 0)) return md__fail(m, MD_ERR_ARG, "md_balance_standard: x must be >= 0");
    return md_step(m, md_standard_balance_steps(m, x));
}

/* ==========================================================================
   10. Energy bookkeeping
   ========================================================================== */
/* elastic energy of slot s of row i, weighted 1/2 for pairs of actives */
static double md__slot_elastic(const md_model *m, int i, size_t s)
{
    int j = m->nBall[s];
    double kn = m->aKN[i] * (double)m->aKN[j], kns = m->aKN[i] + (double)m->aKN[j];
    double ks = m->aKS[i] * (double)m->aKS[j], kss = m->aKS[i] + (double)m->aKS[j];
    double Kn = kns > 0 ? kn / kns : 0, Ks = kss > 0 ? ks / kss : 0, e = 0;
    double fx = m->nFnX[s], fy = m->nFnY[s], fz = m->nFnZ[s];
    if (j == m->aNum - 1) return 0;
    if (Kn > 0) e += 0.5 * (fx * fx + fy * fy + fz * fz) / Kn;
    if (m->nFsX && Ks > 0) {
        double x = m->nFsX[s], y = m->nFsY[s], z = m->nFsZ[s];
        e += 0.5 * (x * x + y * y + z * z) / Ks;
    }
    return j < m->mNum ? 0.5 * e : e;
}

static void md__energy_terms(const md_model *m, double *kin, double *ela)
{
    int i, s;
    double k = 0, e = 0;
    for (i = 0; i < m->mNum; i++)
        k += 0.5 * m->mM[i] * ((double)m->mVX[i] * m->mVX[i] + (double)m->mVY[i] * m->mVY[i] + (double)m->mVZ[i] * m->mVZ[i]);
    if (m->nBall)
        for (i = 0; i < m->mNum; i++)
            for (s = 0; s < m->nCol; s++) e += md__slot_elastic(m, i, (size_t)i * m->nCol + s);
    *kin = k;
    *ela = e;
}

MD_API md_result md_energy_reset(md_model *m)
{
    double k, e;
    int i, h;
    if (!m) return MD_ERR_ARG;
    if (!m->track_energy)
        return md__fail(m, MD_ERR_STATE, "md_energy_reset: the model was made with track_energy = 0");
    for (i = 0; i < m->mNum; i++) {
        for (h = 0; h < MD_HEAT_COUNT; h++) m->mHeat[h][i] = 0;
        m->mWork[i] = m->mEgrav[i] = 0;
    }
    md__energy_terms(m, &k, &e);
    m->energy0 = k + e;
    return MD_OK;
}

MD_API md_result md_energy(const md_model *m, md_energies *out)
{
    md_energies e;
    int i, h;
    if (!m || !out) return MD_ERR_ARG;
    memset(&e, 0, sizeof e);
    md__energy_terms(m, &e.kinetic, &e.elastic);
    if (m->track_energy)
        for (i = 0; i < m->mNum; i++) { /* fixed order: same bits for any thread count */
            for (h = 0; h < MD_HEAT_COUNT; h++) e.heat[h] += m->mHeat[h][i];
            e.work += m->mWork[i];
            e.gravity += m->mEgrav[i];
        }
    for (h = 0; h < MD_HEAT_COUNT; h++) e.heat_total += e.heat[h];
    e.mechanical = e.kinetic + e.elastic + e.gravity;
    e.budget = e.mechanical + e.heat_total - e.work - m->energy0;
    e.scale = fabs(m->energy0) + e.heat_total + fabs(e.work) + fabs(e.gravity) + e.kinetic + e.elastic;
    e.budget_relative = e.scale > 0 ? fabs(e.budget) / e.scale : 0;
    *out = e;
    return MD_OK;
}

/* ==========================================================================
   11. Read-back: slot forces, wall forces, element stress
   ========================================================================== */
MD_API void md_slot_force(const md_model *m, int i, int s, md_real f[3])
{
    size_t a = (size_t)i * m->nCol + s;
    f[0] = m->nFnX[a]; f[1] = m->nFnY[a]; f[2] = m->nFnZ[a];
    if (m->nFsX) { f[0] += m->nFsX[a]; f[1] += m->nFsY[a]; f[2] += m->nFsZ[a]; }
}

MD_API md_result md_element_contact_force(const md_model *m, md_real *fx, md_real *fy, md_real *fz)
{
    int i, s;
    if (!m || !fx || !fy || !fz) return MD_ERR_ARG;
    memset(fx, 0, (size_t)m->aNum * sizeof *fx);
    memset(fy, 0, (size_t)m->aNum * sizeof *fy);
    memset(fz, 0, (size_t)m->aNum * sizeof *fz);
    if (!m->nBall) return MD_OK;
    for (i = 0; i < m->mNum; i++)
        for (s = 0; s < m->nCol; s++) {
            int j = m->nBall[(size_t)i * m->nCol + s];
            md_real f[3];
            if (j == m->aNum - 1) continue;
            md_slot_force(m, i, s, f);
            fx[i] += f[0]; fy[i] += f[1]; fz[i] += f[2];
            if (j >= m->mNum) { fx[j] -= f[0]; fy[j] -= f[1]; fz[j] -= f[2]; }
        }
    return MD_OK;
}

MD_API md_result md_element_stress(const md_model *m, md_real *out)
{
    int i, s;
    if (!m || !out) return MD_ERR_ARG;
    memset(out, 0, (size_t)m->mNum * 6 * sizeof *out);
    if (!m->nBall) return MD_OK;
    for (i = 0; i < m->mNum; i++) {
        md_real *o = out + (size_t)i * 6, R = m->aR[i], V = (md_real)(4.0 / 3.0 * MD__PI) * R * R * R;
        for (s = 0; s < m->nCol; s++) {
            int j = m->nBall[(size_t)i * m->nCol + s];
            md_real f[3], n[3], L;
            if (j == m->aNum - 1) continue;
            n[0] = m->aX[j] - m->aX[i]; n[1] = m->aY[j] - m->aY[i]; n[2] = m->aZ[j] - m->aZ[i];
            L = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
            if (!(L > 0)) continue;
            n[0] *= R / L; n[1] *= R / L; n[2] *= R / L; /* branch vector to the contact */
            md_slot_force(m, i, s, f);
            o[0] += f[0] * n[0]; o[1] += f[1] * n[1]; o[2] += f[2] * n[2];
            o[3] += (md_real)0.5 * (f[0] * n[1] + f[1] * n[0]);
            o[4] += (md_real)0.5 * (f[0] * n[2] + f[2] * n[0]);
            o[5] += (md_real)0.5 * (f[1] * n[2] + f[2] * n[1]);
        }
        for (s = 0; s < 6; s++) o[s] /= V;
    }
    return MD_OK;
}

#ifdef MD__GCC_OPTIONS_PUSHED
#pragma GCC pop_options
#endif
#endif /* MATDEM_IMPLEMENTATION_DONE */
#endif /* MATDEM_IMPLEMENTATION */

/*
MIT License

Copyright (c) 2026 the matdem.h authors

Permission is hereby granted, free of charge, to any person obtaining a copy of
this software and associated documentation files (the "Software"), to deal in
the Software without restriction, including without limitation the rights to
use, copy, modify, merge, publish, distribute, sublicense, and/or sell copies
of the Software, and to permit persons to whom the Software is furnished to do
so, subject to the following conditions:

The above copyright notice and this permission notice shall be included in all
copies or substantial portions of the Software.

THE SOFTWARE IS PROVIDED "AS IS", WITHOUT WARRANTY OF ANY KIND, EXPRESS OR
IMPLIED, INCLUDING BUT NOT LIMITED TO THE WARRANTIES OF MERCHANTABILITY,
FITNESS FOR A PARTICULAR PURPOSE AND NONINFRINGEMENT. IN NO EVENT SHALL THE
AUTHORS OR COPYRIGHT HOLDERS BE LIABLE FOR ANY CLAIM, DAMAGES OR OTHER
LIABILITY, WHETHER IN AN ACTION OF CONTRACT, TORT OR OTHERWISE, ARISING FROM,
OUT OF OR IN CONNECTION WITH THE SOFTWARE OR THE USE OR OTHER DEALINGS IN THE
SOFTWARE.
*/
