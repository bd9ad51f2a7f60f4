/* Pictures, curves and files. Independent answers: PNGs are
   decoded by stb_image (and checked by pngcheck), the VTK file by VTK's own
   reader (python3-vtk9), CSV by sscanf; checkpoints are compared array by
   array with memcmp, and a loaded model must step on to the same bits. */
#include <stdlib.h>
#if defined(__has_include)
#if __has_include(<stb/stb_image.h>)
#define TF_HAVE_STB 1
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wsign-compare"
#pragma GCC diagnostic ignored "-Wunused-parameter"
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#pragma GCC diagnostic ignored "-Wimplicit-fallthrough"
#pragma GCC diagnostic ignored "-Wpedantic"
#endif
#define STB_IMAGE_IMPLEMENTATION
#define STBI_ONLY_PNG
#define STBI_NO_STDIO
#include <stb/stb_image.h>
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif
#endif
#endif
#if !defined(_WIN32)
#include <dirent.h>
#include <unistd.h>
#endif

#include "sink.h"

static const unsigned char *tf_px(const md_image *img, int x, int y) { return img->rgb + ((size_t)y * img->w + x) * 3; }
static int tf_same(const unsigned char *a, const unsigned char *b) { return a[0] == b[0] && a[1] == b[1] && a[2] == b[2]; }

/* a model of single elements placed by hand (radius per element) */
static void tf_place(md_model *m, int n, const double *x, const double *y, const double *z,
                     const double *r, const int *gid, md_kind kind)
{
    md_real X[64], Y[64], Z[64], R[64];
    int G[64], e;
    md_obj o;
    for (e = 0; e < n; e++) { X[e] = x[e]; Y[e] = y[e]; Z[e] = z[e]; R[e] = r[e]; G[e] = gid ? gid[e] : 0; }
    o.n = n; o.x = X; o.y = Y; o.z = Z; o.r = R; o.groupId = G;
    CHECK(md_add_elements(m, &o, 0, kind, NULL) == MD_OK, "place elements: %s", m->error);
}

/* ---------------------------------------------------------------- PNG */
/* The built-in PNG (fixed-Huffman deflate, Sub filter) must decode, with a
   real decoder, to exactly the pixels in memory: a noisy picture (mostly
   literals, every byte value), a flat one (long matches and far distances)
   and a 1 x 1 one. */
static void tf_png_check(const md_image *img, const char *what)
{
    tf_sink s = {NULL, 0, 0};
    CHECK(md_image_png_to(img, tf_sink_write, &s) == MD_OK, "%s: encode", what);
#ifdef TF_HAVE_STB
    {
        int w = 0, h = 0, c = 0;
        unsigned char *d = stbi_load_from_memory(s.p, (int)s.n, &w, &h, &c, 3);
        CHECK(d != NULL, "%s: stb_image decodes the PNG (%s)", what, d ? "" : stbi_failure_reason());
        if (d) {
            CHECK(w == img->w && h == img->h && c == 3, "%s: %d x %d x %d", what, w, h, c);
            CHECK(memcmp(d, img->rgb, (size_t)w * h * 3) == 0, "%s: decoded pixels equal the rendered ones", what);
            stbi_image_free(d);
        }
    }
#endif
    free(s.p);
}

static void test_png_roundtrip(void)
{
    md_image img;
    uint32_t seed = 12345;
    size_t k;
    int x, y;
    TEST("PNG: decodes with stb_image to the exact pixels; pngcheck accepts it");
    md_image_init(&img, 257, 131);
    for (k = 0; k < (size_t)img.w * img.h * 3; k++) { seed = seed * 1664525u + 1013904223u; img.rgb[k] = (unsigned char)(seed >> 24); }
    tf_png_check(&img, "noise");
    for (y = 0; y < img.h; y++) /* flat colour with a few stripes */
        for (x = 0; x < img.w; x++) {
            unsigned char *p = img.rgb + ((size_t)y * img.w + x) * 3;
            p[0] = (unsigned char)(x / 64 * 60); p[1] = 200; p[2] = (unsigned char)(y % 50 == 0 ? 0 : 255);
        }
    tf_png_check(&img, "flat");
    md_image_free(&img);
    md_image_init(&img, 1, 1);
    img.rgb[0] = 1; img.rgb[1] = 2; img.rgb[2] = 3;
    tf_png_check(&img, "1x1");
    md_image_free(&img);
    CHECK(md_image_init(&img, 0, 5) == MD_ERR_ARG, "a 0 x 5 picture is refused");
#if !defined(_WIN32)
    if (system("command -v pngcheck >/dev/null 2>&1") == 0) {
        md_image_init(&img, 300, 200);
        md_image_rect(&img, 20, 20, 120, 90, (const unsigned char *)"\x10\x80\xf0");
        md_image_text(&img, 10, 150, 2, (const unsigned char *)"\0\0\0", "pngcheck 0123");
        CHECK(md_image_write_png(&img, "build/tf_check.png") == MD_OK, "write build/tf_check.png");
        CHECK(system("pngcheck -q build/tf_check.png >/dev/null") == 0, "pngcheck accepts the PNG");
        md_image_free(&img);
    } else
        printf("    (pngcheck not installed: skipped)\n");
#endif
}

static void test_ppm(void)
{
    md_image img;
    FILE *f;
    char magic[3] = {0};
    int w = 0, h = 0, mx = 0;
    unsigned char px[6];
    TEST("PPM: header and bytes read back");
    md_image_init(&img, 2, 1);
    memcpy(img.rgb, "\x01\x02\x03\xfa\xfb\xfc", 6);
    CHECK(md_image_write_ppm(&img, "build/tf.ppm") == MD_OK, "write");
    f = fopen("build/tf.ppm", "rb");
    CHECK(f && fscanf(f, "%2s %d %d %d", magic, &w, &h, &mx) == 4 && fgetc(f) == '\n' && fread(px, 1, 6, f) == 6,
          "read back");
    if (f) fclose(f);
    CHECK(strcmp(magic, "P6") == 0 && w == 2 && h == 1 && mx == 255 && memcmp(px, img.rgb, 6) == 0, "P6 2 1 255 + pixels");
    md_image_free(&img);
}

/* ---------------------------------------------------------------- views */
/* jet's anchors, from its definition (MATLAB): independent of the code's
   trapezoid formula */
static void test_colormap(void)
{
    static const double t[7] = {0, 0.125, 0.375, 0.5, 0.625, 0.875, 1};
    static const unsigned char want[7][3] = {{0, 0, 128}, {0, 0, 255}, {0, 255, 255}, {128, 255, 128},
                                            {255, 255, 0}, {255, 0, 0}, {128, 0, 0}};
    unsigned char c[3];
    int k;
    TEST("colour map: jet anchors dark blue, blue, cyan, yellow, red, dark red");
    for (k = 0; k < 7; k++) {
        md_colormap(t[k], c);
        CHECK(tf_same(c, want[k]), "t = %g -> (%d, %d, %d), expected (%d, %d, %d)", t[k], c[0], c[1], c[2],
              want[k][0], want[k][1], want[k][2]);
    }
    md_colormap(-5, c);
    CHECK(tf_same(c, want[0]), "below the range clamps to the low end");
    md_colormap(NAN, c);
    CHECK(tf_same(c, want[0]), "NaN gives the low end, not garbage");
}

/* 2D: element radius 3 mm with range [0, 8 mm] is value 3/8: the disc's
   centre is cyan exactly, and the colour bar row nearest in colour to it
   sits 3/8 of the way up the bar (within a pixel). */
static void test_colorbar_and_projection_2d(void)
{
    md_model m;
    md_view v;
    md_image img = {0, 0, NULL};
    double x[3] = {0, 0.03, -0.03}, y[3] = {0, 0, 0}, z[3] = {0, 0.01, 0}, r[3] = {0.003, 0.002, 0.003};
    double px, py, frac, range[2];
    int plot[4], bar[4], row, best = -1, bestd = 1 << 30, yy;
    unsigned char cyan[3] = {0, 255, 255};
    TEST("2D view: projection, flat disc colour, colour bar, wall green");
    tc_model(&m, 0, 0, 2);
    tf_place(&m, 2, x, y, z, r, NULL, MD_MODEL);
    tf_place(&m, 1, x + 2, y + 2, z + 2, r + 2, NULL, MD_WALL);
    v = md_default_view(&m);
    v.field = MD_FIELD_RADIUS;
    v.range[0] = 0; v.range[1] = 0.008;
    v.center[0] = v.center[1] = v.center[2] = 0;
    v.pixels_per_m = 5000;
    CHECK(md_render(&m, &v, &img, range) == MD_OK, "render: %s", m.error);
    CHECK(range[0] == 0 && range[1] == 0.008, "the view's range is used");
    md_view_layout(&v, plot, bar);
    /* by hand: 2D looks along +Y with Z up, so x -> right, z -> up */
    md_view_project(&v, 0.03, 0, 0.01, &px, &py, NULL);
    CHECK(fabs(px - (0.5 * (plot[0] + plot[2]) + 150)) < 1e-9 && fabs(py - (0.5 * (plot[1] + plot[3]) - 50)) < 1e-9,
          "projection of (0.03, 0, 0.01): (%g, %g)", px, py);
    md_view_project(&v, 0, 0, 0, &px, &py, NULL);
    CHECK(tf_same(tf_px(&img, (int)px, (int)py), cyan), "element 0 (value 3/8) is cyan at its centre: (%d %d %d)",
          tf_px(&img, (int)px, (int)py)[0], tf_px(&img, (int)px, (int)py)[1], tf_px(&img, (int)px, (int)py)[2]);
    CHECK(tf_same(tf_px(&img, (int)px + 18, (int)py), v.background), "background just outside its 15-pixel radius");
    CHECK(!tf_same(tf_px(&img, (int)px + 13, (int)py), v.background), "disc still inside at 13 pixels");
    md_view_project(&v, -0.03, 0, 0, &px, &py, NULL);
    CHECK(tf_same(tf_px(&img, (int)px, (int)py), (const unsigned char *)"\x28\xaa\x3c"), "the wall is MatDEM green");
    for (yy = bar[1]; yy < bar[3]; yy++) {
        const unsigned char *c = tf_px(&img, (bar[0] + bar[2]) / 2, yy);
        int d = abs(c[0] - cyan[0]) + abs(c[1] - cyan[1]) + abs(c[2] - cyan[2]);
        if (d < bestd) { bestd = d; best = yy; }
    }
    row = best;
    frac = (bar[3] - (row + 0.5)) / (double)(bar[3] - bar[1]);
    CHECK(fabs(frac - 0.375) * (bar[3] - bar[1]) <= 1.0, "colour bar: cyan at %.4f of its height, expected 0.375", frac);
    md_image_free(&img);
    md_model_free(&m);
}

/* 3D looking down -Z: X right, Y up. A sphere nearer the camera hides one
   behind it whatever the drawing order (z-buffer), and the centre pixel is
   the base colour times the Lambert shade 0.35 + 0.65 * 0.70. */
static void test_depth_3d(void)
{
    md_model m;
    md_view v;
    md_image img = {0, 0, NULL};
    double x[2] = {0.004, 0}, y[2] = {0, 0}, z[2] = {0.01, 0}, r[2] = {0.005, 0.005};
    int g[2] = {1, 0};
    double px, py, pz;
    const unsigned char *c;
    unsigned char base[3];
    TEST("3D view: depth order by z-buffer, shading, filters");
    tc_model(&m, 0, 0, 3);
    tf_place(&m, 2, x, y, z, r, g, MD_MODEL); /* the upper (nearer) one first */
    v = md_default_view(&m);
    md_view_axis(&v, 'Z', -1);
    v.field = MD_FIELD_GROUP; v.range[0] = 0; v.range[1] = 1;
    v.pixels_per_m = 4000;
    CHECK(md_render(&m, &v, &img, NULL) == MD_OK, "render: %s", m.error);
    md_view_project(&v, 0.002, 0, 0, &px, &py, &pz);
    CHECK(fabs(pz) < 1e-15, "depth of z = 0 is 0 looking down from the centre");
    c = tf_px(&img, (int)px, (int)py); /* overlap: the upper sphere (group 1, red end) wins */
    CHECK(c[0] > 0 && c[2] == 0, "overlap shows the nearer sphere (got %d %d %d)", c[0], c[1], c[2]);
    md_view_project(&v, 0.004, 0, 0.01, &px, &py, NULL);
    md_colormap(1, base);
    c = tf_px(&img, (int)floor(px), (int)floor(py));
    {   /* Lambert: the sphere's normal at the pixel centre against the light
           direction (-0.6, 0.6, 0.529) of the camera frame (right, up, to the
           camera); the pixel centre is off the sphere's by under a pixel */
        double rp = 0.005 * v.pixels_per_m, ex = floor(px) + 0.5 - px, ey = floor(py) + 0.5 - py;
        double n0 = ex / rp, n1 = -ey / rp, n2 = sqrt(1 - n0 * n0 - n1 * n1);
        int want = (int)(base[0] * (0.35 + 0.65 * (-0.6 * n0 + 0.6 * n1 + 0.529150262212918 * n2)) + 0.5);
        CHECK(abs(c[0] - want) <= 1 && c[1] == 0 && c[2] == 0, "centre pixel red %d, expected %d", c[0], want);
    }
    /* group filter: only group 0, so the pixel of the upper sphere's far edge is now the lower one or background */
    v.group = 0;
    CHECK(md_render(&m, &v, &img, NULL) == MD_OK, "render group 0");
    md_view_project(&v, 0.008, 0, 0.01, &px, &py, NULL);
    CHECK(tf_same(tf_px(&img, (int)px, (int)py), v.background), "group 1 is filtered out");
    md_view_project(&v, 0, 0, 0, &px, &py, NULL);
    c = tf_px(&img, (int)px, (int)py);
    CHECK(c[2] > 0 && c[0] == 0, "group 0 is drawn (blue end)");
    /* slice on z: only the upper one */
    v.group = -1; v.slice_axis = 2; v.slice_lo = 0.005; v.slice_hi = 1;
    CHECK(md_render(&m, &v, &img, NULL) == MD_OK, "render slice");
    md_view_project(&v, -0.003, 0, 0, &px, &py, NULL);
    CHECK(tf_same(tf_px(&img, (int)px, (int)py), v.background), "the lower sphere is outside the slice");
    /* refusals leave the picture alone and say why */
    v.width = 3;
    CHECK(md_render(&m, &v, &img, NULL) == MD_ERR_ARG && strstr(m.error, "picture") != NULL, "a 3-pixel view is refused");
    v = md_default_view(&m);
    v.field = MD_FIELD_DISPLACEMENT;
    CHECK(md_render(&m, &v, &img, NULL) == MD_ERR_ARG && strstr(m.error, "reference") != NULL, "displacement needs a reference");
    md_image_free(&img);
    md_model_free(&m);
}

/* bonds are dark lines between centres; a bond broken by pulling the pair
   apart is a tensile crack drawn red at the contact point */
static void test_bonds_cracks(void)
{
    md_model m;
    md_view v;
    md_image img = {0, 0, NULL};
    double x[2] = {0, 0.01}, y[2] = {0, 0}, z[2] = {0, 0}, r[2] = {0.005, 0.005};
    double px, py;
    const unsigned char ink[3] = {40, 40, 40}, red[3] = {220, 0, 0};
    TEST("bonds as lines, a tensile crack red at its place");
    tc_model(&m, 0, 0, 2);
    tf_place(&m, 2, x, y, z, r, NULL, MD_MODEL);
    md_connect_all(&m, 1e-9);
    CHECK(md_bond_count(&m) == 1, "one bond");
    v = md_default_view(&m);
    v.show_bonds = 1; v.show_cracks = 1; v.radius_scale = 0.3;
    v.center[0] = 0.005; v.pixels_per_m = 10000;
    md_render(&m, &v, &img, NULL);
    md_view_project(&v, 0.005, 0, 0, &px, &py, NULL);
    CHECK(tf_same(tf_px(&img, (int)floor(px), (int)floor(py)), ink), "the bond line passes the midpoint");
    md_set_standard_dt(&m);
    m.mVX[0] = -5; m.mVX[1] = 5; /* pull apart: the bond breaks in tension */
    md_step(&m, 200);
    CHECK(m.nCrack == 1 && m.cracks[0].type == MD_CRACK_TENSILE, "one tensile crack (%lld)", (long long)m.nCrack);
    md_render(&m, &v, &img, NULL);
    if (m.nCrack == 1) {
        md_view_project(&v, m.cracks[0].x, m.cracks[0].y, m.cracks[0].z, &px, &py, NULL);
        CHECK(tf_same(tf_px(&img, (int)px, (int)py), red), "red mark at the crack point");
    }
    md_image_free(&img);
    md_model_free(&m);
}

/* one element's contact forces: an element pressed on a wall by gravity has
   one force, up, of m g; its arrow ends 3 radii above the centre */
static void test_element_forces(void)
{
    md_model m;
    md_view v;
    md_image img = {0, 0, NULL};
    double x[1] = {0}, y[1] = {0}, z[1] = {0.01}, zw[1] = {0}, r[1] = {0.005};
    double px, py;
    const unsigned char blue[3] = {0, 60, 230};
    TEST("element forces: the arrow of the wall's push, compression blue");
    tc_model(&m, 9.8, 0.5, 2);
    tf_place(&m, 1, x, y, z, r, NULL, MD_MODEL);
    tf_place(&m, 1, x, y, zw, r, NULL, MD_WALL);
    md_set_standard_dt(&m);
    md_step(&m, 5000);
    v = md_default_view(&m);
    v.element = 0; v.radius_scale = 0.5; v.pixels_per_m = 4000;
    v.center[2] = 0.01;
    CHECK(md_render(&m, &v, &img, NULL) == MD_OK, "render: %s", m.error);
    md_view_project(&v, 0, 0, m.aZ[0] + 2.0 * 0.005, &px, &py, NULL); /* on the shaft, 2 of 3 radii up */
    CHECK(tf_same(tf_px(&img, (int)floor(px), (int)floor(py)), blue), "arrow shaft above the element");
    md_view_project(&v, 0, 0, m.aZ[0] + 4.0 * 0.005, &px, &py, NULL);
    CHECK(tf_same(tf_px(&img, (int)floor(px), (int)floor(py)), v.background), "nothing beyond the tip");
    v.element = 7;
    CHECK(md_render(&m, &v, &img, NULL) == MD_ERR_ARG, "an element that does not exist is refused");
    md_image_free(&img);
    md_model_free(&m);
}

/* ---------------------------------------------------------------- fields */
static void test_fields(void)
{
    md_model m, q;
    md_reference ref;
    md_model_desc d = md_default_model_desc();
    double x[2] = {0, 0.02}, y[2] = {0, 0}, z[2] = {0, 0}, r[2] = {0.005, 0.005}, val[3];
    md_real dx[1] = {0.001}, dy[1] = {0}, dz[1] = {-0.002};
    int id[1] = {1};
    TEST("fields: values against direct formulas; walls NaN; refusals");
    tc_model(&m, 0, 0, 3);
    tf_place(&m, 1, x, y, z, r, NULL, MD_MODEL);
    tf_place(&m, 1, x + 1, y + 1, z + 1, r + 1, NULL, MD_WALL);
    m.mVX[0] = 3; m.mVY[0] = 4;
    CHECK(md_field_values(&m, MD_FIELD_VELOCITY, NULL, val) == MD_OK && val[0] == 5 && isnan(val[1]), "|v| = 5, wall NaN");
    CHECK(md_field_values(&m, MD_FIELD_KINETIC, NULL, val) == MD_OK, "kinetic");
    CHECK_REL(val[0], 0.5 * m.mM[0] * 25, 1e-15, "kinetic 1/2 m v^2");
    md_reference_take(&m, &ref);
    md_move_elements(&m, 1, id, dx, dy, dz);
    CHECK(md_field_values(&m, MD_FIELD_DISP_Z, &ref, val) == MD_OK && val[1] == m.aZ[1] - 0.0 && val[0] == 0,
          "the wall's dz is its move");
    md_field_values(&m, MD_FIELD_DISPLACEMENT, &ref, val);
    CHECK_REL(val[1], sqrt(0.001 * 0.001 + 0.002 * 0.002), 1e-12, "|displacement| of the moved wall");
    md_field_values(&m, MD_FIELD_GROUP, NULL, val);
    CHECK(val[0] == 0 && val[1] == 0, "group ids");
    CHECK(md_field_from_name("heat_shear") == MD_FIELD_HEAT_SHEAR && md_field_from_name("nonsense") == -1, "names");
    md_reference_free(&ref);
    md_model_free(&m);
    d.track_energy = 0;
    md_model_init(&q, &d);
    CHECK(md_field_values(&q, MD_FIELD_HEAT_TOTAL, NULL, val) == MD_ERR_STATE && strstr(q.error, "track_energy"),
          "heats need track_energy");
    md_model_free(&q);
}

/* ---------------------------------------------------------------- history */
static void tf_user(md_model *m, void *user, double *values)
{
    (void)user;
    values[0] = (double)m->step * 2;
    values[1] = m->aZ[0];
}

static void test_history(void)
{
    md_model m;
    md_history h;
    md_plot p;
    md_image img = {0, 0, NULL};
    md_energies e;
    const char *names[2] = {"twice_step", "z0"}, *units[2] = {"", "m"};
    double x[1] = {0}, y[1] = {0}, z[1] = {0.02}, r[1] = {0.005};
    int64_t k, found = 0;
    FILE *f;
    TEST("history: rows every n steps, energies as md_energy, CSV, plot");
    tc_model(&m, 9.8, 0, 3);
    tf_place(&m, 1, x, y, z, r, NULL, MD_MODEL);
    md_set_standard_dt(&m);
    CHECK(md_history_init(&h, 30, 2, names, units) == MD_OK, "init");
    CHECK(md_history_run(&m, &h, 100, tf_user, NULL) == MD_OK, "run");
    /* rows at steps 0, 30, 60, 90, 100 */
    CHECK(h.nRow == 5 && h.data[4 * h.nCol + MD_H_STEP] == 100 && h.data[3 * h.nCol + MD_H_STEP] == 90, "rows %lld", (long long)h.nRow);
    md_energy(&m, &e);
    CHECK(h.data[4 * h.nCol + MD_H_KINETIC] == e.kinetic && h.data[4 * h.nCol + MD_H_GRAVITY] == e.gravity, "last row = md_energy");
    CHECK(h.data[2 * h.nCol + MD_H_BUILTIN] == 120 && h.data[4 * h.nCol + MD_H_BUILTIN + 1] == m.aZ[0], "user columns");
    CHECK(md_history_column(&h, "z0") == MD_H_BUILTIN + 1 && md_history_column(&h, "heat_shear") == MD_H_HEAT_SHEAR, "columns by name");
    CHECK(md_history_write_csv(&h, "build/tf_history.csv") == MD_OK, "csv");
    f = fopen("build/tf_history.csv", "r");
    if (f) {
        char line[4096];
        double v0, v1;
        CHECK(fgets(line, sizeof line, f) && strncmp(line, "step,time [s],kinetic [J]", 25) == 0, "header: %.40s", line);
        for (k = 0; k < h.nRow && fgets(line, sizeof line, f); k++)
            if (sscanf(line, "%lf,%lf", &v0, &v1) == 2 && v0 == h.data[k * h.nCol] && v1 == h.data[k * h.nCol + 1]) found++;
        fclose(f);
    }
    CHECK(found == h.nRow, "every row reads back exactly (%lld of %lld)", (long long)found, (long long)h.nRow);
    p = md_default_plot();
    p.n_y = 1; p.y_col[0] = MD_H_KINETIC; p.title = "kinetic";
    CHECK(md_plot_history(&h, &p, &img) == MD_OK && img.w == 800 && img.h == 500, "plot");
    {   /* the curve rises from the lower left to the upper right corner of the frame */
        int xx, yy, lo = 0, hi = 0;
        for (yy = 0; yy < img.h; yy++)
            for (xx = 0; xx < img.w; xx++)
                if (tf_same(tf_px(&img, xx, yy), (const unsigned char *)"\x00\x5a\xc8")) {
                    if (xx < 150 && yy > 350) lo++;
                    if (xx > 700 && yy < 200) hi++;
                }
        CHECK(lo > 0 && hi > 0, "curve pixels at both ends (%d, %d)", lo, hi);
    }
    p.n_y = 9;
    CHECK(md_plot_history(&h, &p, &img) == MD_ERR_ARG, "9 curves are refused");
    {   /* an axis far from zero with a range below its rounding: the tick
           loop once stalled here (t += step left t unchanged) */
        double fx[3] = {1e20, 1e20 + 65536, 1e20 + 131072}, fy[3] = {1, 2, 3};
        const double *ys[1] = {fy};
        CHECK(md_plot_curves(&img, 300, 200, NULL, "x", "y", 3, fx, 1, ys, NULL) == MD_OK, "far-off axis plots");
    }
    md_image_free(&img);
    md_history_free(&h);
    md_model_free(&m);
}

/* ---------------------------------------------------------------- files */
/* a bonded 2D block on walls, stepped until some bonds broke: every kind of
   state a checkpoint must carry (bonds, shear history, cracks, heats) */
static void tf_block(md_model *m, int nx, int nz)
{
    md_real X[400], Y[400], Z[400], R[400];
    md_obj o;
    int i, k, n = 0;
    tc_model(m, 9.8, 0.02, 2);
    for (k = 0; k < nz; k++)
        for (i = 0; i < nx; i++) {
            X[n] = (2 * i + (k & 1)) * 0.005; Y[n] = 0; Z[n] = 0.005 + k * 0.005 * sqrt(3.0); R[n] = 0.005; n++;
        }
    o.n = n; o.x = X; o.y = Y; o.z = Z; o.r = R; o.groupId = NULL;
    md_add_elements(m, &o, 0, MD_MODEL, NULL);
    for (i = 0, n = 0; i < nx + 6; i++) { X[n] = (i - 3) * 0.01; Y[n] = 0; Z[n] = -0.005; R[n] = 0.005; n++; }
    o.n = n;
    md_add_elements(m, &o, 0, MD_WALL, NULL);
    md_connect_all(m, 1e-9);
    md_set_standard_dt(m);
    for (i = 0; i < m->mNum; i++) { m->mVZ[i] = -2.0; m->mVX[i] = 0.3 * (i % 3 - 1); }
    md_energy_reset(m);
    md_step(m, 600);
}

/* every array of the three tables, bit for bit, and the scalars */
static int tf_models_equal(md_model *a, md_model *b, char *why, size_t nwhy)
{
    md__field fa[MD__MAX_FIELDS], fb[MD__MAX_FIELDS];
    int t, k, n, nb;
    if (a->aNum != b->aNum || a->mNum != b->mNum || a->nCol != b->nCol || a->step != b->step ||
        memcmp(&a->time, &b->time, sizeof a->time) || memcmp(&a->dT, &b->dT, sizeof a->dT) ||
        memcmp(&a->energy0, &b->energy0, sizeof a->energy0) || a->nMat != b->nMat || a->nCrack != b->nCrack ||
        a->in->needRebuild != b->in->needRebuild || a->dims != b->dims || memcmp(&a->dSide, &b->dSide, sizeof a->dSide)) {
        snprintf(why, nwhy, "counts or scalars differ");
        return 0;
    }
    /* the settings that came after version 1 of the format */
    if (a->watchdog != b->watchdog || a->domain_on != b->domain_on || memcmp(a->domain, b->domain, sizeof a->domain) ||
        a->reference_kernel != b->reference_kernel || a->in->needPrime != b->in->needPrime || a->in->dtChecked != b->in->dtChecked ||
        memcmp(&a->in->dtCheckedValue, &b->in->dtCheckedValue, sizeof a->in->dtCheckedValue) || a->shear != b->shear ||
        a->track_energy != b->track_energy || a->rebuild_every_step != b->rebuild_every_step ||
        a->in->anyMoved != b->in->anyMoved || a->nRebuild != b->nRebuild ||
        memcmp(&a->gravity, &b->gravity, sizeof a->gravity) || memcmp(&a->damping_rate, &b->damping_rate, 8) ||
        memcmp(&a->dSide_rate, &b->dSide_rate, 8)) {
        snprintf(why, nwhy, "settings differ");
        return 0;
    }
    /* the group table and the force cuts, element by element */
    if (a->nGroup != b->nGroup || a->nForceCut != b->nForceCut) {
        snprintf(why, nwhy, "group or force-cut counts differ (%d/%d, %d/%d)", a->nGroup, b->nGroup, a->nForceCut, b->nForceCut);
        return 0;
    }
    for (k = 0; k < a->nGroup; k++) {
        const md_group *p = &a->groups[k], *q = &b->groups[k];
        if (strcmp(p->name, q->name) || p->n != q->n || p->protect != q->protect || p->mat != q->mat ||
            (p->n && memcmp(p->ids, q->ids, (size_t)p->n * sizeof *p->ids))) {
            snprintf(why, nwhy, "group %d ('%s') differs", k, p->name);
            return 0;
        }
    }
    for (k = 0; k < a->nForceCut; k++) {
        const md_force_cut *p = &a->forceCuts[k], *q = &b->forceCuts[k];
        if (p->nA != q->nA || p->nB != q->nB || (p->nA && memcmp(p->a, q->a, (size_t)p->nA * sizeof(int))) ||
            (p->nB && memcmp(p->b, q->b, (size_t)p->nB * sizeof(int)))) {
            snprintf(why, nwhy, "force cut %d differs", k);
            return 0;
        }
    }
    if (memcmp(a->Mats, b->Mats, (size_t)a->nMat * sizeof *a->Mats)) { /* no padding in md_material */
        snprintf(why, nwhy, "materials differ");
        return 0;
    }
    for (k = 0; k < (int)a->nCrack; k++) { /* md_crack has padding: field by field */
        const md_crack *p = &a->cracks[k], *q = &b->cracks[k];
        if (p->i != q->i || p->j != q->j || p->type != q->type || p->step != q->step ||
            memcmp(&p->x, &q->x, 8) || memcmp(&p->y, &q->y, 8) || memcmp(&p->z, &q->z, 8)) {
            snprintf(why, nwhy, "crack %d differs", k);
            return 0;
        }
    }
    for (t = 0; t < 3; t++) {
        size_t count = t == 0 ? (size_t)a->aNum : t == 1 ? (size_t)a->mNum : (size_t)a->mNum * a->nCol;
        n = t == 0 ? md__a_fields(a, fa) : t == 1 ? md__m_fields(a, fa) : md__slot_fields(a, fa, 1);
        nb = t == 0 ? md__a_fields(b, fb) : t == 1 ? md__m_fields(b, fb) : md__slot_fields(b, fb, 1);
        if (n != nb) { snprintf(why, nwhy, "table %d sizes differ", t); return 0; }
        for (k = 0; k < n; k++) {
            void *pa = md__fget(fa[k]), *pb = md__fget(fb[k]);
            if (!pa != !pb || (pa && memcmp(pa, pb, count * fa[k].size) != 0)) {
                snprintf(why, nwhy, "array %s differs", fa[k].name);
                return 0;
            }
        }
    }
    return 1;
}

/* 100 steps rebuilding nBall every step, then 600 as usual, on a saved
   model and its loaded copy: the state must survive rebuilds alike */
static void tf_step_both(md_model *a, md_model *b)
{
    char why[128] = "";
    a->rebuild_every_step = b->rebuild_every_step = 1;
    md_step(a, 100);
    md_step(b, 100);
    a->rebuild_every_step = b->rebuild_every_step = 0;
    md_step(a, 600);
    md_step(b, 600);
    CHECK(a->nRebuild > 100, "the steps include neighbour rebuilds (%d)", a->nRebuild);
    CHECK(tf_models_equal(a, b, why, sizeof why), "after 700 more steps each: %s", why);
}

static void test_checkpoint_roundtrip(void)
{
    md_model a, b;
    tf_sink s = {NULL, 0, 0}, s2 = {NULL, 0, 0};
    char why[128] = "";
    FILE *f;
    TEST("checkpoint: bit-exact round trip, steps on to the same bits");
    tf_block(&a, 12, 6);
    CHECK(a.nCrack > 0 && md_bond_count(&a) > 0 && a.nFsX && a.mHeat[0], "the scene has cracks (%lld), bonds and shear",
          (long long)a.nCrack);
    CHECK(md_checkpoint_write(&a, tf_sink_write, &s) == MD_OK, "write: %s", a.error);
    md_model_init(&b, NULL);
    CHECK(md_checkpoint_load_memory(&b, s.p, s.n) == MD_OK, "load: %s", b.error);
    CHECK(tf_models_equal(&a, &b, why, sizeof why), "loaded = saved: %s", why);
    CHECK(md_checkpoint_write(&b, tf_sink_write, &s2) == MD_OK && s2.n == s.n && memcmp(s.p, s2.p, s.n) == 0,
          "saving the loaded model gives the same bytes");
    tf_step_both(&a, &b);
    /* through a file: temp name, then rename */
    remove("build/tf_ck.mdck");
    CHECK(md_checkpoint_save(&a, "build/tf_ck.mdck") == MD_OK, "save: %s", a.error);
    f = fopen("build/tf_ck.mdck.tmp", "rb");
    CHECK(f == NULL, "no temp file is left behind");
    if (f) fclose(f);
    CHECK(md_checkpoint_load(&b, "build/tf_ck.mdck") == MD_OK && tf_models_equal(&a, &b, why, sizeof why), "file round trip: %s %s", b.error, why);
    CHECK(md_checkpoint_save(&a, "build/no/such/dir/x.mdck") == MD_ERR_IO, "an unwritable path is MD_ERR_IO");
    CHECK(md_checkpoint_load(&b, "build/no/such/file.mdck") == MD_ERR_IO && tf_models_equal(&a, &b, why, sizeof why),
          "a missing file is MD_ERR_IO and the model stays");
    free(s.p); free(s2.p);
    md_model_free(&a);
    md_model_free(&b);
}

/* groups on a tf_block model: "upper" (actives above the lowest row) and
   "lower" (the lowest row) with no force between them, "floor" (the walls)
   protected and with material 0, "none" empty */
static void tf_add_groups(md_model *m)
{
    int up[400], lo[400], fl[400], nu = 0, nl = 0, nf = 0, i;
    md_real zmin = m->aZ[0];
    for (i = 0; i < m->mNum; i++) if (m->aZ[i] < zmin) zmin = m->aZ[i];
    for (i = 0; i < m->mNum; i++) {
        if (m->aZ[i] < zmin + 0.004) lo[nl++] = i;
        else up[nu++] = i;
    }
    for (i = m->mNum; i < m->aNum - 1; i++) fl[nf++] = i;
    /* given in descending order: md_add_group sorts */
    for (i = 0; i < nu / 2; i++) { int t = up[i]; up[i] = up[nu - 1 - i]; up[nu - 1 - i] = t; }
    md_add_group(m, "upper", nu, up);
    md_add_group(m, "lower", nl, lo);
    md_add_group(m, "floor", nf, fl);
    md_add_group(m, "none", 0, NULL);
    md_set_group_mat(m, "floor", 0);
    md_protect_group(m, "floor", 1);
    md_remove_group_force(m, "upper", "lower");
}

/* is any element of group g1 in a row of g2 or the other way? */
static int tf_pairs_between(const md_model *m, const char *g1, const char *g2)
{
    const md_group *a = md_get_group(m, g1), *b = md_get_group(m, g2);
    int i, c, n = 0;
    if (!a || !b || !m->nBall) return -1;
    for (i = 0; i < m->mNum; i++) {
        int ina = md__in_sorted(a->ids, a->n, i), inb = md__in_sorted(b->ids, b->n, i);
        for (c = 0; c < m->nCol; c++) {
            int j = m->nBall[(size_t)i * m->nCol + c];
            if (j == m->aNum - 1) continue;
            if ((ina && md__in_sorted(b->ids, b->n, j)) || (inb && md__in_sorted(a->ids, a->n, j))) n++;
        }
    }
    return n;
}

static void test_checkpoint_groups(void)
{
    md_model a, b;
    tf_sink s = {NULL, 0, 0}, s2 = {NULL, 0, 0};
    char why[128] = "";
    double lo[3] = {-1, -1, -1}, hi[3] = {1, 1, 1};
    int before, del = 0, k;
    TEST("checkpoint: groups, protection, group materials, force cuts and the later settings round trip; "
         "the model steps on to the same bits");
    tf_block(&a, 12, 6);
    {
        /* the lowest row touches the one above: the cut below has pairs to remove */
        int up[400], lo2[400], nu = 0, nl = 0, i;
        md_real zmin = a.aZ[0];
        for (i = 0; i < a.mNum; i++) if (a.aZ[i] < zmin) zmin = a.aZ[i];
        for (i = 0; i < a.mNum; i++) { if (a.aZ[i] < zmin + 0.004) lo2[nl++] = i; else up[nu++] = i; }
        md_add_group(&a, "upper", nu, up); md_add_group(&a, "lower", nl, lo2);
        before = tf_pairs_between(&a, "upper", "lower");
        md_del_group(&a, "upper"); md_del_group(&a, "lower");
    }
    CHECK(before > 0, "the two groups touch before the cut (%d slots)", before);
    tf_add_groups(&a);
    CHECK(a.nGroup == 4 && a.nForceCut == 1 && tf_pairs_between(&a, "upper", "lower") == 0 && a.in->needPrime == 1,
          "groups (%d), one cut (%d), no pairs across it, a prime pending (%d)", a.nGroup, a.nForceCut, a.in->needPrime);
    /* settings away from their defaults, so the loaded values cannot be
       defaults by luck */
    md_set_domain(&a, lo, hi);
    a.in->dtChecked = a.step - 3;
    a.in->dtCheckedValue = a.dT * 0.5;
    CHECK(md_checkpoint_write(&a, tf_sink_write, &s) == MD_OK, "write: %s", a.error);
    md_model_init(&b, NULL);
    CHECK(md_checkpoint_load_memory(&b, s.p, s.n) == MD_OK, "load: %s", b.error);
    CHECK(tf_models_equal(&a, &b, why, sizeof why), "loaded = saved, groups element by element: %s", why);
    CHECK(b.domain_on == 1 && b.watchdog == 1 && b.in->needPrime == 1 && b.in->dtChecked == a.step - 3, "settings loaded");
    CHECK(md_checkpoint_write(&b, tf_sink_write, &s2) == MD_OK && s2.n == s.n && memcmp(s.p, s2.p, s.n) == 0,
          "saving the loaded model gives the same bytes");
    /* protection and group materials act in the loaded model */
    CHECK(md_del_group(&b, "floor") == MD_ERR_STATE && md_del_element(&b, 1, &b.groups[2].ids[0], NULL) == MD_ERR_STATE,
          "the protected group and its elements cannot be deleted after loading");
    CHECK(md_get_group(&b, "floor") && md_get_group(&b, "floor")->mat == 0, "the group material is there");
    tf_step_both(&a, &b);
    CHECK(tf_pairs_between(&b, "upper", "lower") == 0, "the force cut holds through the loaded model's rebuilds");
    /* renumbering after loading: the group table and the cut follow in both */
    CHECK(md_del_element(&a, 1, &del, NULL) == MD_OK && md_del_element(&b, 1, &del, NULL) == MD_OK,
          "deleting an element: %s %s", a.error, b.error);
    for (k = 0; k < 2; k++) { md_group_mat2model(k ? &b : &a); md_step(k ? &b : &a, 300); }
    CHECK(tf_models_equal(&a, &b, why, sizeof why) && tf_pairs_between(&b, "upper", "lower") == 0,
          "after a deletion, groupMat2Model and 300 steps each: %s", why);
    free(s.p); free(s2.p);
    md_model_free(&a);
    md_model_free(&b);
}

/* files of before the group table and the later settings (format version 1
   with MODL lists of 11 and 7): they load, with md_model_init's defaults */
static void test_checkpoint_v1(void)
{
    FILE *f = fopen("tests/corpus/old_v1_2d_cracks.mdck", "rb");
    unsigned char *buf;
    long n = 0;
    md_model m;
    unsigned long long d;
    TEST("checkpoint: a version-1 file (scalar normal force) is refused by name, model untouched");
    if (!f) { CHECK(0, "tests/corpus/old_v1_2d_cracks.mdck missing"); return; }
    fseek(f, 0, SEEK_END); n = ftell(f); fseek(f, 0, SEEK_SET);
    buf = (unsigned char *)malloc((size_t)(n > 0 ? n : 1));
    if (n > 0 && fread(buf, 1, (size_t)n, f) != (size_t)n) n = 0;
    fclose(f);
    CHECK(n > 48 && md__unle(buf + 8, 4) == 1, "the file says version 1");
    md_model_init(&m, NULL);
    d = tc_digest(&m);
    CHECK(md_checkpoint_load_memory(&m, buf, (size_t)n) == MD_ERR_FORMAT && strstr(m.error, "version 1"),
          "refused: %s", m.error);
    CHECK(tc_digest(&m) == d, "model untouched");
    md_model_free(&m);
    free(buf);
}

/* the chunk at byte offset *pos: tag, length; returns the payload offset */
static size_t tf_chunk(const unsigned char *p, size_t pos, char tag[5], uint64_t *len)
{
    memcpy(tag, p + pos, 4); tag[4] = 0;
    *len = md__unle(p + pos + 4, 8);
    return pos + 12;
}

/* rewrite the CRC of the chunk at pos after editing it (a hostile file
   that passes the checksum) */
static void tf_recrc(unsigned char *p, size_t pos)
{
    md__crc c;
    uint64_t len = md__unle(p + pos + 4, 8);
    md__crc_init(&c);
    md__le(p + pos + 12 + len, md__crc_add(&c, 0, p + pos, 12 + (size_t)len), 4);
}

static void test_checkpoint_hostile(void)
{
    md_model a, b;
    tf_sink s = {NULL, 0, 0};
    unsigned char *q;
    size_t L, pos, modl = 0, nball = 0;
    int bad_ok = 0, bad_rc = 0, changed = 0, flips_ok = 0;
    char tag[5], why[128];
    uint64_t len;
    TEST("checkpoint: every truncation and byte flip refused, hostile counts refused, unknown chunks skipped");
    tf_block(&a, 4, 3);
    tf_add_groups(&a); /* the GRPS chunk with groups and a cut goes through every truncation and flip too */
    md_checkpoint_write(&a, tf_sink_write, &s);
    md_model_init(&b, NULL);
    md_checkpoint_load_memory(&b, s.p, s.n); /* b: a valid model that must survive every refusal */
    q = (unsigned char *)malloc(s.n + 64);
    for (L = 0; L < s.n; L++) {
        md_result r;
        memcpy(q, s.p, L); /* a fresh copy so that reads past L would be caught by ASan */
        r = md_checkpoint_load_memory(&b, q, L);
        if (r == MD_OK) bad_ok++;
        else if (r != MD_ERR_FORMAT) bad_rc++;
        if (b.aNum != a.aNum) changed++;
    }
    CHECK(bad_ok == 0 && bad_rc == 0 && changed == 0, "%zu truncations: %d loaded, %d not FORMAT, %d changed the model",
          s.n, bad_ok, bad_rc, changed);
    for (L = 0; L < s.n; L++) { /* each byte flipped: the checksum or a check catches it */
        memcpy(q, s.p, s.n);
        q[L] ^= 0x5a;
        if (md_checkpoint_load_memory(&b, q, s.n) == MD_OK) flips_ok++;
    }
    CHECK(flips_ok == 0, "%d of %zu single-byte flips were loaded", flips_ok, s.n);
    CHECK(tf_models_equal(&a, &b, why, sizeof why), "the model is untouched by all refusals: %s", why);
    /* find the MODL chunk and the nBall array */
    for (pos = 24; pos + 12 <= s.n;) {
        size_t pay = tf_chunk(s.p, pos, tag, &len);
        if (strcmp(tag, "MODL") == 0) modl = pos;
        if (strcmp(tag, "ARAY") == 0 && memcmp(s.p + pay + 4, "nBall", 5) == 0 && s.p[pay + 2] == 5) nball = pos;
        pos = pay + (size_t)len + 4;
    }
    CHECK(modl == 24 && nball > 0, "chunks found");
    /* GRPS: hostile counts, ids and names with a good checksum */
    {
        size_t grps = 0, pay, g0, g1, cut;
        uint64_t n0, n1, n2;
        for (pos = 24; pos + 12 <= s.n;) {
            size_t p2 = tf_chunk(s.p, pos, tag, &len);
            if (strcmp(tag, "GRPS") == 0) grps = pos;
            pos = p2 + (size_t)len + 4;
        }
        CHECK(grps > 0 && md__unle(s.p + grps + 12, 4) == 4, "GRPS chunk with 4 groups found");
        pay = grps + 12; g0 = pay + 4;
        n0 = md__unle(s.p + g0 + 40, 4);                    /* upper */
        g1 = g0 + 44 + 4 * (size_t)n0; n1 = md__unle(s.p + g1 + 40, 4); /* lower */
        n2 = md__unle(s.p + g1 + 44 + 4 * n1 + 40, 4);      /* floor */
        cut = g1 + 44 + 4 * (size_t)n1 + 44 + 4 * (size_t)n2 + 44; /* after "none" */
        CHECK(n0 >= 2 && n1 >= 1 && n2 >= 1 && md__unle(s.p + cut, 4) == 1, "layout as expected");
        {
            struct { size_t at; uint64_t v; int bytes; const char *want; } ed[] = {
                {0, (uint64_t)1 << 30, 4, "cannot fit"},       /* group count */
                {4 + 40, (uint64_t)1 << 30, 4, "claims"},      /* id count of a group */
                {4 + 44, 0, 4, "ascending"},                   /* second id: replaced below by the first */
                {4 + 44, 0, 4, "out of range"},                /* first id = the virtual element (below) */
                {4 + 32, 2, 4, "protect"},
                {4 + 36, 1, 4, "material"},                    /* 1 material in the model */
                {4 + 36, (uint32_t)-2, 4, "material"},
                {4, 0, 1, "name"},                             /* empty name */
                {0, 0, 0, "name"},                             /* no NUL: 32 letters (below) */
                {4 + 20, 'x', 1, "name"},                      /* not zero-padded */
                {0, 0, 0, "twice"},                            /* duplicate name (below) */
                {0, 0, 0, "reserved"},                         /* "group..." (below) */
                {0, 33, 4, "force cuts"},                      /* cut count (at cut) */
                {0, (uint64_t)1 << 30, 4, "claims"},           /* a cut's nA (at cut + 4) */
                {0, 0, 0, "too many"},                         /* a trailing byte (below) */
            };
            int e, ne = (int)(sizeof ed / sizeof ed[0]);
            for (e = 0; e < ne; e++) {
                size_t n = s.n;
                memcpy(q, s.p, s.n);
                if (e == 2) memcpy(q + g0 + 48, q + g0 + 44, 4);
                else if (e == 3) md__le(q + g0 + 44, (uint64_t)a.aNum - 1, 4);
                else if (e == 8) memset(q + g0, 'x', 32);
                else if (e == 10) memcpy(q + g0, q + g1, 32);
                else if (e == 11) memcpy(q + g0, "groupX", 6);
                else if (e == 12) md__le(q + cut, ed[e].v, 4);
                else if (e == 13) md__le(q + cut + 4, ed[e].v, 4);
                else if (e == 14) {
                    /* one byte more in the chunk: its length grows, the rest moves up */
                    size_t end = grps + 12 + (size_t)md__unle(s.p + grps + 4, 8);
                    memcpy(q, s.p, end);
                    q[end] = 0;
                    memcpy(q + end + 1, s.p + end, s.n - end);
                    md__le(q + grps + 4, md__unle(s.p + grps + 4, 8) + 1, 8);
                    n = s.n + 1;
                } else md__le(q + pay + ed[e].at, ed[e].v, ed[e].bytes);
                tf_recrc(q, grps);
                CHECK(md_checkpoint_load_memory(&b, q, n) == MD_ERR_FORMAT && strstr(b.error, ed[e].want) &&
                      tf_models_equal(&a, &b, why, sizeof why), "GRPS edit %d refused (%s): %s", e, ed[e].want, b.error);
            }
        }
        /* without GRPS (a file of before it) the file loads with no groups */
        {
            size_t glen = 12 + (size_t)md__unle(s.p + grps + 4, 8) + 4;
            memcpy(q, s.p, grps);
            memcpy(q + grps, s.p + grps + glen, s.n - grps - glen);
            CHECK(md_checkpoint_load_memory(&b, q, s.n - glen) == MD_OK && b.nGroup == 0 && b.nForceCut == 0,
                  "a file without GRPS loads with no groups: %s", b.error);
            md_checkpoint_load_memory(&b, s.p, s.n);
        }
    }
    /* aNum of 2^30 with a good checksum: refused before allocating */
    memcpy(q, s.p, s.n);
    md__le(q + modl + 12 + 4, (uint64_t)1 << 30, 8);
    tf_recrc(q, modl);
    CHECK(md_checkpoint_load_memory(&b, q, s.n) == MD_ERR_FORMAT && strstr(b.error, "need"), "huge aNum: %s", b.error);
    /* nCol beyond aNum */
    memcpy(q, s.p, s.n);
    md__le(q + modl + 12 + 4 + 16, (uint64_t)1 << 40, 8);
    tf_recrc(q, modl);
    CHECK(md_checkpoint_load_memory(&b, q, s.n) == MD_ERR_FORMAT && strstr(b.error, "nCol"), "huge nCol: %s", b.error);
    /* an nBall id out of range */
    memcpy(q, s.p, s.n);
    {
        size_t pay = nball + 12, nl = 5, data = pay + 4 + nl + 12;
        md__le(q + data, 99999, 4);
        tf_recrc(q, nball);
    }
    CHECK(md_checkpoint_load_memory(&b, q, s.n) == MD_ERR_FORMAT && strstr(b.error, "nBall"), "nBall out of range: %s", b.error);
    /* a chunk of a later version, inserted before END: skipped */
    {
        size_t end = s.n - 16; /* END chunk: 12 + 0 + 4 */
        unsigned char extra[12 + 5 + 4];
        memcpy(extra, "XTRA", 4); /* a tag no version uses: GRPS is taken by groups */
        md__le(extra + 4, 5, 8);
        memcpy(extra + 12, "hello", 5);
        memcpy(q, s.p, end);
        memcpy(q + end, extra, sizeof extra);
        tf_recrc(q, end);
        memcpy(q + end + sizeof extra, s.p + end, 16);
        CHECK(md_checkpoint_load_memory(&b, q, s.n + sizeof extra) == MD_OK && tf_models_equal(&a, &b, why, sizeof why),
              "unknown chunk skipped: %s", b.error);
    }
    CHECK(md_checkpoint_load_memory(&b, "MATDEMCK", 8) == MD_ERR_FORMAT && strstr(b.error, "header"), "8 bytes: %s", b.error);
    free(q); free(s.p);
    md_model_free(&a);
    md_model_free(&b);
}

/* replay tests/corpus (seeds and fuzzer finds): nothing may crash, a file
   either loads (and then steps) or is refused as damaged */
static void test_corpus(void)
{
#if !defined(_WIN32)
    DIR *d = opendir("tests/corpus");
    struct dirent *e;
    int files = 0, wrong = 0, loaded = 0, seeds_bad = 0;
    TEST("checkpoint: replay of the fuzz corpus in tests/corpus");
    if (!d) { CHECK(0, "tests/corpus missing"); return; }
    while ((e = readdir(d)) != NULL) {
        char path[512];
        FILE *f;
        unsigned char *buf;
        long n;
        md_model m;
        md_result r;
        if (e->d_name[0] == '.') continue;
        snprintf(path, sizeof path, "tests/corpus/%s", e->d_name);
        f = fopen(path, "rb");
        if (!f) continue;
        fseek(f, 0, SEEK_END); n = ftell(f); fseek(f, 0, SEEK_SET);
        buf = (unsigned char *)malloc((size_t)(n > 0 ? n : 1));
        if (n > 0 && fread(buf, 1, (size_t)n, f) != (size_t)n) n = 0;
        fclose(f);
        md_model_init(&m, NULL);
        r = md_checkpoint_load_memory(&m, buf, (size_t)n);
        if (r == MD_OK) { loaded++; if (m.dT > 0 && m.dT <= md_standard_dt(&m)) md_step(&m, 3); }
        else if (r != MD_ERR_FORMAT) wrong++;
        /* the seeds are real models (one with walls only: bond arrays, no rows) */
        if (strncmp(e->d_name, "seed_", 5) == 0 && r != MD_OK) { seeds_bad++; printf("    %s: %s\n", path, m.error); }
        md_model_free(&m);
        free(buf);
        files++;
    }
    closedir(d);
    CHECK(files >= 4 && wrong == 0 && loaded >= 4 && seeds_bad == 0, "%d files, %d loaded, %d gave another error, %d seeds refused",
          files, loaded, wrong, seeds_bad);
#endif
}

/* CSV of elements read back with sscanf: positions and velocities exact */
static void test_csv_elements(void)
{
    md_model m;
    FILE *f;
    char line[8192];
    int rows = 0, exact = 0, vcol = -1, c;
    TEST("CSV of elements: one row per element, values exact");
    tf_block(&m, 5, 3);
    CHECK(md_write_csv(&m, "build/tf_elements.csv", NULL) == MD_OK, "write: %s", m.error);
    f = fopen("build/tf_elements.csv", "r");
    if (f && fgets(line, sizeof line, f)) {
        char *t = strtok(line, ",\n");
        for (c = 0; t; c++, t = strtok(NULL, ",\n")) if (strcmp(t, "vz") == 0) vcol = c;
        while (fgets(line, sizeof line, f)) {
            int id;
            char kind[8];
            double x, y, z, v = 0;
            char *p = line;
            if (sscanf(line, "%d,%7[a-z],%lf,%lf,%lf", &id, kind, &x, &y, &z) != 5) continue;
            for (c = 0; c < vcol && p; c++) { p = strchr(p, ','); if (p) p++; }
            if (p) v = strtod(p, NULL);
            if (id == rows && x == m.aX[id] && y == m.aY[id] && z == m.aZ[id] &&
                (id < m.mNum ? v == m.mVZ[id] : (strcmp(kind, "wall") == 0 && strncmp(p, "nan", 3) == 0)))
                exact++;
            rows++;
        }
    }
    if (f) fclose(f);
    CHECK(vcol > 4 && rows == m.aNum - 1 && exact == rows, "%d rows (%d exact), expected %d", rows, exact, m.aNum - 1);
    md_model_free(&m);
}

/* VTK read by VTK itself (tools/vtk_check.py, python3-vtk9), compared with
   the CSV of the same model */
static void test_vtk(void)
{
    md_model m;
    md_reference ref;
    char cmd[512];
    TEST("VTK legacy file read by VTK's reader, equal to the CSV");
    tf_block(&m, 6, 4);
    md_reference_take(&m, &ref);
    md_step(&m, 100); /* displacements that are not zero */
    CHECK(md_write_vtk(&m, "build/tf.vtk", &ref) == MD_OK && md_write_csv(&m, "build/tf_vtk.csv", &ref) == MD_OK, "write");
    md_reference_free(&ref);
#if !defined(_WIN32)
    if (system("/usr/bin/python3 -c 'import vtk' >/dev/null 2>&1") == 0) {
        snprintf(cmd, sizeof cmd, "/usr/bin/python3 tools/vtk_check.py build/tf.vtk build/tf_vtk.csv %d %lld",
                 m.aNum - 1, (long long)md_bond_count(&m));
        CHECK(system(cmd) == 0, "tools/vtk_check.py: VTK reads %d points and %lld bond lines matching the CSV",
              m.aNum - 1, (long long)md_bond_count(&m));
    } else
        printf("    (python3 vtk not installed: skipped; apt-get install python3-vtk9)\n");
#else
    (void)cmd;
#endif
    md_model_free(&m);
}

static void test_frames(void)
{
    md_model m;
    md_frames fr;
    md_view v;
    FILE *f0, *f1;
    double lo;
    TEST("frames: numbered files, colour range fixed by the first frame");
    tf_block(&m, 4, 2);
    v = md_default_view(&m);
    v.field = MD_FIELD_VELOCITY; v.width = 64; v.height = 48;
    remove("build/tf_frame_0000.png"); remove("build/tf_frame_0001.png");
    CHECK(md_frames_init(&fr, "build/tf_frame_", ".png", &v) == MD_OK, "init");
    CHECK(md_frames_write(&m, &fr) == MD_OK, "frame 0: %s", m.error);
    lo = fr.view.range[0];
    CHECK(fr.view.range[0] < fr.view.range[1], "the range is fixed after frame 0");
    md_step(&m, 50);
    CHECK(md_frames_write(&m, &fr) == MD_OK && fr.next == 2 && fr.view.range[0] == lo, "frame 1, same range");
    f0 = fopen("build/tf_frame_0000.png", "rb"); f1 = fopen("build/tf_frame_0001.png", "rb");
    CHECK(f0 && f1, "build/tf_frame_0000.png and _0001.png exist");
    if (f0) fclose(f0);
    if (f1) fclose(f1);
    md_model_free(&m);
}

static void run_files_tests(void)
{
    printf("pictures, curves and files\n");
    test_png_roundtrip();
    test_ppm();
    test_colormap();
    test_colorbar_and_projection_2d();
    test_depth_3d();
    test_bonds_cracks();
    test_element_forces();
    test_fields();
    test_history();
    test_checkpoint_roundtrip();
    test_checkpoint_groups();
    test_checkpoint_v1();
    test_checkpoint_hostile();
    test_corpus();
    test_csv_elements();
    test_vtk();
    test_frames();
}
