/* Section 12 of matdem.h, read-back and fields. Independent answers: field
   values against their direct formulas (|v|, 1/2 m v^2, the displacement of
   a moved wall from a reference), NaN for walls where a field has no value,
   the refusal of a heat field without track_energy. */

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

static void run_readback_tests(void)
{
    printf("12. read-back and fields\n");
    test_fields();
}
