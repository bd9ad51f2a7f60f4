/* tests/digest.h - a digest of what a model holds, blind to the
   neighbour matrix's layout (rebuilt state): every setting, list and
   element array (aX0.. excluded: positions at the last rebuild), then
   every slot that holds state, by pair. Used by test_alloc.c and the API
   fuzzer to see that a refusal changed nothing. Needs the implementation
   (it reads the field tables). */
#ifndef MD_TEST_DIGEST_H
#define MD_TEST_DIGEST_H
#include <stdint.h>
#include <string.h>

static void td_h(uint64_t *h, const void *p, size_t n)
{
    const unsigned char *c = (const unsigned char *)p;
    uint64_t w;
    for (; n >= 8; n -= 8, c += 8) {
        memcpy(&w, c, 8);
        *h = (*h ^ w) * 0x9E3779B97F4A7C15ull;
        *h ^= *h >> 29;
    }
    while (n--) { *h ^= *c++; *h *= 1099511628211ull; }
}
#define TD_H(h, v) td_h(h, &(v), sizeof(v))

static void td_h_settings(uint64_t *h, const md_model *m)
{
    int k;
    TD_H(h, m->aNum); TD_H(h, m->mNum); TD_H(h, m->dims); TD_H(h, m->shear); TD_H(h, m->track_energy);
    TD_H(h, m->rebuild_every_step); TD_H(h, m->reference_kernel); TD_H(h, m->watchdog);
    TD_H(h, m->domain_on); TD_H(h, m->contact_law); TD_H(h, m->in->overlapCheck); TD_H(h, m->in->needPrime);
    TD_H(h, m->in->anyMoved); TD_H(h, m->dT); TD_H(h, m->dSide); TD_H(h, m->dSide_rate); TD_H(h, m->gravity);
    TD_H(h, m->damping_rate); TD_H(h, m->overlap_limit); TD_H(h, m->step); TD_H(h, m->time);
    TD_H(h, m->energy0); TD_H(h, m->in->dtChecked); TD_H(h, m->in->dtCheckedValue);
    for (k = 0; k < 6; k++) TD_H(h, m->domain[k]);
    TD_H(h, m->nMat);
    for (k = 0; k < m->nMat; k++) {
        const md_material *t = &m->Mats[k];
        td_h(h, t->name, strlen(t->name));
        td_h(h, &t->E, (size_t)((const char *)(&t->mass + 1) - (const char *)&t->E));
    }
}

static int td_with_cracks = 1; /* 0: the digest leaves the crack log out */

static void td_h_lists(uint64_t *h, const md_model *m)
{
    int64_t c;
    int g;
    if (td_with_cracks) TD_H(h, m->nCrack);
    for (c = 0; c < m->nCrack && td_with_cracks; c++) {
        const md_crack *k = &m->cracks[c];
        TD_H(h, k->i); TD_H(h, k->j); TD_H(h, k->type); TD_H(h, k->step);
        TD_H(h, k->x); TD_H(h, k->y); TD_H(h, k->z);
    }
    TD_H(h, m->nGroup);
    for (g = 0; g < m->nGroup; g++) {
        const md_group *p = &m->groups[g];
        td_h(h, p->name, strlen(p->name));
        TD_H(h, p->n); TD_H(h, p->protect); TD_H(h, p->mat);
        td_h(h, p->ids, (size_t)p->n * sizeof(int));
    }
    TD_H(h, m->nForceCut);
    for (g = 0; g < m->nForceCut; g++) {
        const md_force_cut *p = &m->forceCuts[g];
        TD_H(h, p->nA); TD_H(h, p->nB);
        td_h(h, p->a, (size_t)p->nA * sizeof(int));
        td_h(h, p->b, (size_t)p->nB * sizeof(int));
    }
}

/* element and active arrays (aX0.. excluded: positions at the last rebuild),
   then every slot that holds state, by pair (the row layout is rebuilt state) */
static void td_h_arrays(uint64_t *h, md_model *m)
{
    md__field f[MD__MAX_FIELDS];
    int n, k, i, s;
    n = md__a_fields(m, f);
    for (k = 0; k < n; k++)
        if (strcmp(f[k].name, "aX0") && strcmp(f[k].name, "aY0") && strcmp(f[k].name, "aZ0"))
            td_h(h, md__fget(f[k]), (size_t)m->aNum * f[k].size);
    n = md__m_fields_opt(m, f, 1);
    for (k = 0; k < n; k++) {
        const void *p = md__fget(f[k]);
        const int present = p != NULL;
        TD_H(h, present);
        if (p) td_h(h, p, (size_t)m->mNum * f[k].size);
    }
    k = m->bFilter != NULL; TD_H(h, k);
    k = m->nClump != NULL; TD_H(h, k);
    if (!m->nBall) return;
    for (i = 0; i < m->mNum; i++)
        for (s = 0; s < m->nCol; s++) {
            const size_t a = (size_t)i * m->nCol + s;
            const int j = m->nBall[a];
            const int bond = m->bFilter ? m->bFilter[a] : 0, brk = m->nBreak ? m->nBreak[a] : 0;
            const md_real zero = 0, fs[3] = {m->nFsX ? m->nFsX[a] : zero, m->nFsY ? m->nFsY[a] : zero,
                                            m->nFsZ ? m->nFsZ[a] : zero};
            const md_real cl = m->nClump ? m->nClump[a] : zero;
            if (j == m->aNum - 1) continue;
            if (!m->cFilter[a] && !m->tFilter[a] && !bond && !brk && m->nFnX[a] == 0 && m->nFnY[a] == 0 &&
                m->nFnZ[a] == 0 && fs[0] == 0 && fs[1] == 0 && fs[2] == 0 && cl == 0)
                continue; /* an empty slot is the same as no slot */
            TD_H(h, i); TD_H(h, j); TD_H(h, m->cFilter[a]); TD_H(h, m->tFilter[a]); TD_H(h, bond); TD_H(h, brk);
            if (bond) TD_H(h, m->nBondRate[a]);
            TD_H(h, m->nFnX[a]); TD_H(h, m->nFnY[a]); TD_H(h, m->nFnZ[a]);
            td_h(h, fs, sizeof fs); TD_H(h, cl);
        }
}

static uint64_t td_digest(md_model *m)
{
    uint64_t h = 1469598103934665603ull;
    td_h_settings(&h, m);
    td_h_lists(&h, m);
    td_h_arrays(&h, m);
    return h;
}

#endif
