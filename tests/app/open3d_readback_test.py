#!/usr/bin/python3
"""What other tools read from our meshes: a textured simulated object (each view with its own
colour gain) through `scan2mesh run`, then its exported PLY and OBJ read by Open3D (legacy API)
and the surface mesh's quality fields by Open3D's tensor API, which keeps custom PLY properties.
The values Open3D reads are checked against the bytes of the PLY parsed here with numpy, and
their ranges against what the fields mean.

usage: open3d_readback_test.py SCAN2MESH SCAN2MESH_SIM WORKDIR     (exit 77: Open3D not installed)
"""
import os
import shutil
import subprocess
import sys

try:
    import numpy as np
    import open3d as o3d
except ImportError as e:
    print(f"SKIP: Open3D is not installed ({e}); tools/setup-debian.sh installs python3-open3d")
    sys.exit(77)

failures = []


def check(what, ok, detail=""):
    print(("ok   " if ok else "FAIL ") + what + (f" ({detail})" if detail and not ok else ""))
    if not ok:
        failures.append(what)


def read_ply_vertices(path):
    """The vertex element of a binary little-endian PLY as a numpy structured array."""
    types = {"char": "i1", "uchar": "u1", "short": "<i2", "ushort": "<u2", "int": "<i4", "uint": "<u4",
             "float": "<f4", "double": "<f8", "int8": "i1", "uint8": "u1", "int16": "<i2", "uint16": "<u2",
             "int32": "<i4", "uint32": "<u4", "float32": "<f4", "float64": "<f8"}
    with open(path, "rb") as f:
        header = []
        while True:
            line = f.readline().decode("ascii").strip()
            header.append(line)
            if line == "end_header":
                break
        body = f.read()
    assert "format binary_little_endian 1.0" in header, path
    fields, count, in_vertex = [], 0, False
    for line in header:
        words = line.split()
        if words[:1] == ["element"]:
            in_vertex = words[1] == "vertex"
            if in_vertex:
                count = int(words[2])
        elif words[:1] == ["property"] and in_vertex:
            fields.append((words[-1], types[words[1]]))
    return np.frombuffer(body, dtype=np.dtype(fields), count=count)


def main():
    s2m, sim, work = sys.argv[1:4]
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    project = os.path.join(work, "blob")
    subprocess.run([sim, "--shape", "blob", "--views", "8", "--top", "--bottom", "--rows", "100", "--cols", "130",
                    "--noise", "0.001", "--texture", "0.8", "--gain-spread", "0.2", "--seed", "3", "-o", project],
                   check=True, stdout=subprocess.DEVNULL)
    with open(os.path.join(project, "project.yaml"), "a") as f:
        f.write("initial_poses: ground_truth.conf\nstages:\n  export:\n    formats: [ply, obj]\n")
    subprocess.run([s2m, "run", "-q", os.path.join(project, "project.yaml")], check=True)

    surface_ply = os.path.join(project, "work", "surface", "mesh.ply")
    ours = read_ply_vertices(surface_ply)
    n = len(ours)
    check("the surface mesh has vertices", n > 1000, str(n))
    rgb = np.stack([ours["red"], ours["green"], ours["blue"]], axis=1).astype(np.float64) / 255.0
    xyz = np.stack([ours["x"], ours["y"], ours["z"]], axis=1).astype(np.float64)
    by_position = {tuple(np.round(p, 5)): c for p, c in zip(xyz, rgb)}

    # Legacy API: the exported PLY (binary, uchar colours) and OBJ (colours as floats after xyz).
    for name in ("mesh.ply", "mesh.obj"):
        mesh = o3d.io.read_triangle_mesh(os.path.join(project, "work", "export", name))
        colors = np.asarray(mesh.vertex_colors)
        check(f"Open3D reads export/{name}: every vertex", len(mesh.vertices) == n, f"{len(mesh.vertices)} vs {n}")
        check(f"Open3D reads export/{name}: vertex colours", mesh.has_vertex_colors() and len(colors) == n)
        if len(colors) == n:
            # Open3D orders an OBJ's vertices as its faces first use them: match by position.
            expected = np.array([by_position.get(tuple(np.round(p, 5)), (-1, -1, -1)) for p in np.asarray(mesh.vertices)])
            worst = float(np.abs(colors - expected).max())
            check(f"export/{name}: the colours of the surface mesh", worst <= 0.5 / 255 + 1e-6, f"off by {worst}")
            check(f"export/{name}: colours vary (a texture, not one tint)", float(colors.std(axis=0).min()) > 0.1)

    # Tensor API: custom vertex properties come through as named attributes.
    cloud = o3d.t.io.read_point_cloud(surface_ply)
    for field in ("distance_to_data", "point_density", "scan_count"):
        present = field in cloud.point
        check(f"Open3D's tensor API reads {field}", present)
        if not present:
            continue
        values = cloud.point[field].numpy().reshape(-1)
        check(f"{field}: one value per vertex", len(values) == n, f"{len(values)} vs {n}")
        if len(values) == n:
            check(f"{field}: the values in the file", np.array_equal(values, ours[field]))
    distance = ours["distance_to_data"]
    density = ours["point_density"]
    scans = ours["scan_count"]
    # The blob's mesh is closed (Poisson, nothing trimmed): every vertex lies near the data, within
    # a few resolutions; a vertex is supported by 1 to 10 scans; densities are positive.
    check("distance_to_data: within [0, 0.1] of an object of size 1", distance.min() >= 0 and distance.max() < 0.1,
          f"{distance.min()}..{distance.max()}")
    check("point_density: positive", density.min() > 0, str(density.min()))
    check("scan_count: whole numbers from 1 to 10", np.array_equal(scans, np.round(scans)) and scans.min() >= 1
          and scans.max() <= 10, f"{scans.min()}..{scans.max()}")
    check("scan_count: most vertices seen by several scans", float(np.median(scans)) >= 2, str(np.median(scans)))
    print(f"{len(failures)} failure(s)")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
