/* viewer: a checkpoint (.mdck) into pictures, curves and files.

   build/viewer MODEL.mdck [options]
     --field NAME        colour by a field (--list-fields shows them)
     --view V            x, y, z, -x, -y, -z (look along that axis), iso, or DX,DY,DZ
     --up X,Y,Z          what is up on the picture (default +Z; +Y looking along Z)
     --slice A:LO:HI     only elements with LO <= A <= HI, A one of x y z (m)
     --group N  --material N   only that group id / material id
     --bonds  --cracks  --no-walls  --no-bar
     --element N         draw the contact forces of active element N
     --radius-scale S    drawn radius / real radius (e.g. 0.3 to see bonds in 3D)
     --range LO:HI       colour range (default: the shown values' min..max)
     --size WxH          picture size in pixels (800x600)
     --title TEXT
     --out PATH          the picture (.png or .ppm); default MODEL.png
     --vtk PATH  --csv PATH   also write the model as VTK / CSV
     --steps N           step the model on N steps first, recording a history
     --every K           record (and draw a frame) every K steps (default N/200, N/50 with frames)
     --curves PATH       plot the energies of that history (.png)
     --history PATH      write that history as CSV
     --frames PREFIX     a numbered picture every K steps while stepping
     --info              print counts, step, time and energies
   Exit status 0 on success, 1 on a library error, 2 on bad usage. */
#define MATDEM_IMPLEMENTATION
#include "matdem.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static void usage(void)
{
    fprintf(stderr, "usage: viewer MODEL.mdck [--field NAME] [--view x|y|z|-x|-y|-z|iso|DX,DY,DZ] [--up X,Y,Z]\n"
                    "       [--slice x|y|z:LO:HI] [--group N] [--material N] [--bonds] [--cracks] [--no-walls]\n"
                    "       [--no-bar] [--element N] [--radius-scale S] [--range LO:HI] [--size WxH] [--title T]\n"
                    "       [--out PATH] [--vtk PATH] [--csv PATH] [--steps N] [--every K] [--curves PATH]\n"
                    "       [--history PATH] [--frames PREFIX] [--info] [--list-fields]\n");
    exit(2);
}

static void check(md_model *m, md_result r, const char *what)
{
    if (r == MD_OK) return;
    fprintf(stderr, "viewer: %s: %s: %s\n", what, md_result_string(r), m ? md_last_error(m) : "");
    exit(1);
}

static int three(const char *s, double v[3]) { return sscanf(s, "%lf,%lf,%lf", &v[0], &v[1], &v[2]) == 3; }

static void info(md_model *m)
{
    md_energies e;
    md_energy(m, &e);
    printf("%d elements (%d active, %d walls), %d materials, %lld bonds, %lld cracks, %d-D\n", m->aNum - 1, m->mNum,
           m->aNum - 1 - m->mNum, m->nMat, (long long)md_bond_count(m), (long long)m->nCrack, m->dims);
    printf("step %lld, time %.6g s, dT %.3g s\n", (long long)m->step, m->time, m->dT);
    printf("energy: kinetic %.6g J, elastic %.6g J, gravity %.6g J, heat %.6g J, work %.6g J, budget %.3g\n",
           e.kinetic, e.elastic, e.gravity, e.heat_total, e.work, e.budget_relative);
}

int main(int argc, char **argv)
{
    md_model m;
    md_view v;
    const char *in = NULL, *out = NULL, *vtk = NULL, *csv = NULL, *curves = NULL, *hist = NULL, *frames = NULL;
    const char *view = NULL, *up = NULL, *field = NULL;
    char def_out[1024];
    long long steps = 0, every = 0;
    int k, want_info = 0;
    md_view opt; /* the options, applied over the model's default view */
    memset(&opt, 0, sizeof opt);
    opt = md_default_view(NULL);
    for (k = 1; k < argc; k++) {
        const char *a = argv[k], *b = k + 1 < argc ? argv[k + 1] : NULL;
#define ARG (b ? (k++, b) : (usage(), ""))
        if (strcmp(a, "--list-fields") == 0) {
            int f;
            for (f = 0; f < MD_FIELD_COUNT; f++) printf("%-14s %s\n", md_field_name((md_field)f), md_field_unit((md_field)f));
            return 0;
        } else if (strcmp(a, "--field") == 0) field = ARG;
        else if (strcmp(a, "--view") == 0) view = ARG;
        else if (strcmp(a, "--up") == 0) up = ARG;
        else if (strcmp(a, "--slice") == 0) {
            char ax;
            const char *s = ARG;
            if (sscanf(s, "%c:%lf:%lf", &ax, &opt.slice_lo, &opt.slice_hi) != 3 || !strchr("xyzXYZ", ax)) usage();
            opt.slice_axis = (ax | 32) - 'x';
        } else if (strcmp(a, "--group") == 0) opt.group = atoi(ARG);
        else if (strcmp(a, "--material") == 0) opt.material = atoi(ARG);
        else if (strcmp(a, "--bonds") == 0) opt.show_bonds = 1;
        else if (strcmp(a, "--cracks") == 0) opt.show_cracks = 1;
        else if (strcmp(a, "--no-walls") == 0) opt.show_walls = 0;
        else if (strcmp(a, "--no-bar") == 0) opt.show_colorbar = 0;
        else if (strcmp(a, "--element") == 0) opt.element = atoi(ARG);
        else if (strcmp(a, "--radius-scale") == 0) opt.radius_scale = atof(ARG);
        else if (strcmp(a, "--range") == 0) { if (sscanf(ARG, "%lf:%lf", &opt.range[0], &opt.range[1]) != 2) usage(); }
        else if (strcmp(a, "--size") == 0) { if (sscanf(ARG, "%dx%d", &opt.width, &opt.height) != 2) usage(); }
        else if (strcmp(a, "--title") == 0) opt.title = ARG;
        else if (strcmp(a, "--out") == 0) out = ARG;
        else if (strcmp(a, "--vtk") == 0) vtk = ARG;
        else if (strcmp(a, "--csv") == 0) csv = ARG;
        else if (strcmp(a, "--steps") == 0) steps = atoll(ARG);
        else if (strcmp(a, "--every") == 0) every = atoll(ARG);
        else if (strcmp(a, "--curves") == 0) curves = ARG;
        else if (strcmp(a, "--history") == 0) hist = ARG;
        else if (strcmp(a, "--frames") == 0) frames = ARG;
        else if (strcmp(a, "--info") == 0) want_info = 1;
        else if (a[0] == '-' || in) usage();
        else in = a;
#undef ARG
    }
    if (!in || steps < 0) usage();
    md_model_init(&m, NULL);
    check(&m, md_checkpoint_load(&m, in), in);
    if (want_info) info(&m);

    /* the view: the model's default (2D: the X-Z plane), then the options */
    v = md_default_view(&m);
    v.width = opt.width; v.height = opt.height;
    v.slice_axis = opt.slice_axis; v.slice_lo = opt.slice_lo; v.slice_hi = opt.slice_hi;
    v.group = opt.group; v.material = opt.material;
    v.show_bonds = opt.show_bonds; v.show_cracks = opt.show_cracks;
    v.show_walls = opt.show_walls; v.show_colorbar = opt.show_colorbar;
    v.element = opt.element; v.radius_scale = opt.radius_scale;
    v.range[0] = opt.range[0]; v.range[1] = opt.range[1];
    v.title = opt.title;
    if (field) {
        int f = md_field_from_name(field);
        if (f < 0) { fprintf(stderr, "viewer: unknown field '%s' (--list-fields)\n", field); return 2; }
        v.field = (md_field)f;
    }
    if (view) {
        if (strcmp(view, "iso") == 0) { v.dir[0] = 0.45; v.dir[1] = 1; v.dir[2] = -0.35; }
        else if ((view[0] == '-' || view[0] == '+') && view[1] && !view[2]) check(&m, md_view_axis(&v, view[1], view[0] == '-' ? -1 : 1), "--view");
        else if (view[0] && !view[1]) check(&m, md_view_axis(&v, view[0], 1), "--view");
        else if (!three(view, v.dir)) usage();
    }
    if (up && !three(up, v.up)) usage();

    /* stepping on: history, frames */
    if (steps > 0) {
        md_history h;
        md_frames fr;
        long long done = 0;
        if (every <= 0) every = steps / (frames ? 50 : 200) > 0 ? steps / (frames ? 50 : 200) : 1;
        check(&m, md_history_init(&h, every, 0, NULL, NULL), "history");
        if (frames) check(&m, md_frames_init(&fr, frames, ".png", &v), "--frames");
        check(&m, md_history_record(&m, &h, NULL), "history");
        while (done < steps) {
            long long n = steps - done < every ? steps - done : every;
            if (frames) check(&m, md_frames_write(&m, &fr), "frame");
            check(&m, md_step(&m, n), "step");
            check(&m, md_history_record(&m, &h, NULL), "history");
            done += n;
        }
        if (frames) { check(&m, md_frames_write(&m, &fr), "frame"); printf("frames: %s0000.png .. %s%04d.png\n", frames, frames, fr.next - 1); }
        if (curves) {
            md_plot p = md_default_plot();
            p.title = "energies";
            check(&m, md_plot_history_file(&h, &p, curves), curves);
            printf("curves: %s\n", curves);
        }
        if (hist) { check(&m, md_history_write_csv(&h, hist), hist); printf("history: %s\n", hist); }
        md_history_free(&h);
        if (want_info) info(&m);
    } else if (curves || hist || frames) {
        fprintf(stderr, "viewer: --curves, --history and --frames need --steps N (a checkpoint holds no history)\n");
        return 2;
    }

    if (!out) {
        size_t n = strlen(in);
        snprintf(def_out, sizeof def_out, "%.*s.png", (int)(n > 5 && strcmp(in + n - 5, ".mdck") == 0 ? n - 5 : n), in);
        out = def_out;
    }
    check(&m, md_render_file(&m, &v, out), out);
    printf("picture: %s\n", out);
    if (vtk) { check(&m, md_write_vtk(&m, vtk, NULL), vtk); printf("vtk: %s\n", vtk); }
    if (csv) { check(&m, md_write_csv(&m, csv, NULL), csv); printf("csv: %s\n", csv); }
    md_model_free(&m);
    return 0;
}
