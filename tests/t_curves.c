/* Section 17 of matdem.h, curves and history. Independent answers: rows at
   the steps asked, the last equal to md_energy; the CSV read back with
   sscanf to the same values; the plot's curve pixels at the corners where
   the curve must pass. */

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

static void run_curves_tests(void)
{
    printf("17. curves and history\n");
    test_history();
}
