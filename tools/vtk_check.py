#!/usr/bin/python3
"""Read a matdem.h VTK file with VTK's own legacy reader and compare it with
the CSV of the same model: point count, bond lines, positions and every
field column (CSV "nan" is 0 in VTK). Exit 0 when all agree.

usage: vtk_check.py model.vtk model.csv n_points n_bonds
(needs python3-vtk9: apt-get install python3-vtk9)"""
import csv
import math
import sys

import vtk


def main():
    vtk_path, csv_path, n_points, n_bonds = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
    reader = vtk.vtkPolyDataReader()
    reader.SetFileName(vtk_path)
    reader.ReadAllScalarsOn()
    reader.ReadAllVectorsOn()
    reader.Update()
    poly = reader.GetOutput()
    bad = []
    if poly.GetNumberOfPoints() != n_points:
        bad.append("points %d, expected %d" % (poly.GetNumberOfPoints(), n_points))
    if poly.GetNumberOfLines() != n_bonds:
        bad.append("lines %d, expected %d" % (poly.GetNumberOfLines(), n_bonds))
    with open(csv_path) as f:
        rows = list(csv.DictReader(f))
    if len(rows) != n_points:
        bad.append("csv rows %d" % len(rows))
    pd = poly.GetPointData()
    checked = 0
    for name in rows[0].keys():
        if name in ("id", "kind"):
            continue
        for i, row in enumerate(rows):
            want = float(row[name])
            want = 0.0 if math.isnan(want) else want
            if name in "xyz":
                got = poly.GetPoint(i)["xyz".index(name)]
            else:
                arr = pd.GetArray(name)
                if arr is None:
                    bad.append("no array %s" % name)
                    break
                got = arr.GetValue(i)
            if got != want:
                bad.append("%s[%d] = %r, csv %r" % (name, i, got, want))
                break
        checked += 1
    vel = pd.GetArray("velocity_xyz")
    if vel is None or vel.GetNumberOfComponents() != 3:
        bad.append("no velocity vectors")
    else:
        for i, row in enumerate(rows):
            if row["kind"] == "model" and tuple(vel.GetTuple3(i)) != (float(row["vx"]), float(row["vy"]), float(row["vz"])):
                bad.append("velocity %d" % i)
                break
    if bad:
        print("vtk_check: " + "; ".join(bad[:5]))
        return 1
    print("vtk_check: VTK read %d points, %d lines, %d columns equal to the CSV" % (n_points, n_bonds, checked))
    return 0


if __name__ == "__main__":
    sys.exit(main())
