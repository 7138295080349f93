#!/usr/bin/env python3
"""Writes the hand-made seed corpus of the fuzz targets into tests/fuzz/corpus/<target>/.

Small files, one per feature a reader handles, so the fuzzer starts from every branch of the
format. Run from anywhere; existing seeds of the same name are overwritten, other files kept.
"""
import os
import struct

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "tests", "fuzz", "corpus")


def put(target, name, data):
    d = os.path.join(ROOT, target)
    os.makedirs(d, exist_ok=True)
    if isinstance(data, str):
        data = data.encode()
    with open(os.path.join(d, name), "wb") as f:
        f.write(data)


def ply_header(fmt, elements, obj_info=()):
    h = "ply\nformat %s 1.0\ncomment seed\n" % fmt
    for o in obj_info:
        h += "obj_info %s\n" % o
    for name, count, props in elements:
        h += "element %s %d\n" % (name, count)
        for p in props:
            h += "property %s\n" % p
    return h + "end_header\n"


def ply():
    pts = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (1, 1, 0.5)]
    xyz = ["float x", "float y", "float z"]
    put("ply", "ascii_points.ply", ply_header("ascii", [("vertex", 4, xyz)]) +
        "".join("%g %g %g\n" % p for p in pts))
    full = xyz + ["float nx", "float ny", "float nz", "uchar red", "uchar green", "uchar blue",
                  "float intensity"]
    put("ply", "ascii_normals_colors.ply", ply_header("ascii", [("vertex", 2, full)], ["sensor_origin 0 0 1"]) +
        "0 0 0 0 0 1 255 0 0 0.5\n1 0 0 0 0 1 0 255 0 0.25\n")
    put("ply", "ascii_faces.ply",
        ply_header("ascii", [("vertex", 4, xyz), ("face", 2, ["list uchar int vertex_indices"])]) +
        "".join("%g %g %g\n" % p for p in pts) + "3 0 1 2\n3 1 3 2\n")
    # Stanford range grid: 2 x 2 cells, one empty.
    put("ply", "range_grid.ply",
        ply_header("ascii", [("vertex", 3, ["float x", "float y", "float z", "float confidence"]),
                             ("range_grid", 4, ["list uchar int vertex_indices"])],
                   ["num_cols 2", "num_rows 2"]) +
        "0 0 0 1\n1 0 0 1\n0 1 0 0.5\n1 0\n1 1\n0\n1 2\n")
    types = ["char a", "uchar b", "short c", "ushort d", "int e", "uint f", "float x", "double y",
             "float32 z", "list uint16 int32 l"]
    for fmt, end in (("binary_little_endian", "<"), ("binary_big_endian", ">")):
        body = b""
        for i in range(2):
            body += struct.pack(end + "bBhHiIfdf", -1, 2, -3, 4, -5, 6, 0.5 * i, 1.5, 2.0)
            body += struct.pack(end + "H", 2) + struct.pack(end + "ii", i, i + 1)
        put("ply", "%s_types.ply" % fmt, ply_header(fmt, [("vertex", 2, types)]).encode() + body)
    body = b"".join(struct.pack("<fff", *p) for p in pts) + \
        struct.pack("<B3i", 3, 0, 1, 2) + struct.pack("<B3i", 3, 1, 3, 2)
    put("ply", "binary_faces.ply",
        ply_header("binary_little_endian", [("vertex", 4, xyz), ("face", 2, ["list uchar int vertex_index"])]).encode() + body)
    # A 20-line cut of a real Stanford scan header with points (CRLF, as the originals).
    cut = ("ply\r\nformat ascii 1.0\r\nobj_info is_cyberware_data 1\r\nobj_info num_cols 3\r\n"
           "obj_info num_rows 1\r\nelement vertex 2\r\nproperty float x\r\nproperty float y\r\n"
           "property float z\r\nelement range_grid 3\r\nproperty list uchar int vertex_indices\r\n"
           "end_header\r\n-0.06325 0.0359793 0.0420873 \r\n-0.06275 0.0360343 0.0425949 \r\n"
           "1 0\r\n0\r\n1 1\r\n")
    put("ply", "stanford_cut.ply", cut)


def pcd():
    def header(fields, size, typ, count, w, h, data, n=None):
        return ("# .PCD v0.7\nVERSION 0.7\nFIELDS %s\nSIZE %s\nTYPE %s\nCOUNT %s\nWIDTH %d\nHEIGHT %d\n"
                "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS %d\nDATA %s\n" % (fields, size, typ, count, w, h,
                                                                     w * h if n is None else n, data))
    put("pcd", "ascii.pcd", header("x y z", "4 4 4", "F F F", "1 1 1", 3, 1, "ascii") +
        "0 0 0\n1 0 0\n0 1 0.5\n")
    put("pcd", "ascii_rgb_intensity.pcd",
        header("x y z normal_x normal_y normal_z rgb intensity", "4 4 4 4 4 4 4 4", "F F F F F F F F",
               "1 1 1 1 1 1 1 1", 2, 1, "ascii") +
        "0 0 0 0 0 1 4278190335 0.5\n1 0 0 0 0 1 1.2e-38 1\n")
    put("pcd", "organised.pcd", header("x y z", "4 4 4", "F F F", "1 1 1", 2, 2, "ascii") +
        "0 0 0\nnan nan nan\n1 1 0\n0 1 0\n")
    body = b"".join(struct.pack("<fffI", i, 0, 1, 0x00ff8800) for i in range(3))
    put("pcd", "binary_rgb.pcd", header("x y z rgb", "4 4 4 4", "F F F U", "1 1 1 1", 3, 1, "binary").encode() + body)
    body = b"".join(struct.pack("<dbhiqBHIQ", i, -1, -2, -3, -4, 1, 2, 3, 4) for i in range(2))
    put("pcd", "binary_int_types.pcd",
        header("x a b c d e f y z", "8 1 2 4 8 1 2 4 8", "F I I I I U U U U", "1 1 1 1 1 1 1 1 1", 2, 1,
               "binary").encode() + body)


def xyz():
    put("xyz", "points.xyz", "# x y z\n0 0 0\n1 0 0\n0 1 0.5\n\n+2 -1e-3 3.5\n")
    put("xyz", "normals.xyz", "0 0 0 0 0 1\r\n1 0 0 0 0 1\r\n")


def kitti():
    put("kitti", "two.bin", b"".join(struct.pack("<4f", i, 2 * i, 0.5, 0.1) for i in range(2)))
    put("kitti", "empty_like.bin", struct.pack("<4f", 0, 0, 0, 0))


def las_file(minor, fmt, n, rgb16=False):
    lengths = {0: 20, 1: 28, 2: 26, 3: 34, 6: 30, 7: 36}
    rgb_off = {2: 20, 3: 28, 7: 30}
    rec = lengths[fmt]
    hsize = {2: 227, 3: 235, 4: 375}[max(minor, 2)]
    h = bytearray(hsize)
    h[0:4] = b"LASF"
    h[24], h[25] = 1, minor
    struct.pack_into("<H", h, 94, hsize)
    struct.pack_into("<I", h, 96, hsize)
    h[104] = fmt
    struct.pack_into("<H", h, 105, rec)
    struct.pack_into("<I", h, 107, 0 if fmt >= 6 else n)
    struct.pack_into("<3d", h, 131, 0.01, 0.01, 0.01)
    struct.pack_into("<3d", h, 155, 0, 0, 0)
    if minor >= 4:
        struct.pack_into("<Q", h, 247, n)
    body = b""
    for i in range(n):
        r = bytearray(rec)
        struct.pack_into("<3iH", r, 0, i * 100, -i * 50, 7, 300 + i)
        if fmt in rgb_off:
            c = (65535, 0, 1000) if rgb16 else (255, 0, 10)
            struct.pack_into("<3H", r, rgb_off[fmt], *c)
        body += bytes(r)
    return bytes(h) + body


def las():
    put("las", "v12_format0.las", las_file(2, 0, 3))
    put("las", "v12_format3_rgb16.las", las_file(2, 3, 2, rgb16=True))
    put("las", "v13_format2_rgb8.las", las_file(3, 2, 2))
    put("las", "v14_format7.las", las_file(4, 7, 2, rgb16=True))
    put("las", "v14_format6.las", las_file(4, 6, 1))


def ptx():
    hdr = "2\n2\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n1 0 0 0\n0 1 0 0\n0 0 1 0\n0.5 0 0 1\n"
    put("ptx", "grid.ptx", hdr + "0 0 1 0.5\n0 0 0 0\n1 0 1 0.25\n1 1 1 0.75\n")
    put("ptx", "grid_rgb.ptx", hdr + "0 0 1 0.5 255 0 0\n0 0 0 0.5 0 0 0\n1 0 1 0.5 0 255 0\n1 1 1 0.5 0 0 255\n")
    put("ptx", "fraction_rgb.ptx", hdr.replace("2\n2\n", "1\n1\n", 1) + "0 0 1 0.5 0.5 0.25 1\n")


def pts():
    put("pts", "plain.pts", "0 0 0\n1 0 0\n0 1 0\n")
    put("pts", "counted.pts", "2\n0 0 0 -100\n1 0 0 50\n1\n2 2 2 0\n")
    put("pts", "rgb.pts", "2\n0 0 0 10 255 0 0\n1 0 0 20 0 255 0\n")
    put("pts", "xyzrgb.pts", "0 0 0 255 128 0\n1 1 1 0 0 0\n")


def mesh():
    put("obj", "quad.obj", "# quad\nv 0 0 0\nv 1 0 0\nv 1 1 0 1\nv 0 1 0\nvn 0 0 1\nvt 0 0\n"
        "g group\nusemtl m\nf 1 2 3 4\nf 1/1 3/1/1 4//1\nf -4 -3 -2\nl 1 2\n")
    put("obj", "triangle.obj", "v 0 0 0\r\nv 1 0 0\r\nv 0 1 0\r\nf 1 2 3\r\n")
    put("stl", "ascii.stl", "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
        "vertex 0 1 0\nendloop\nendfacet\nfacet normal 0 0 1\nouter loop\nvertex 1 0 0\nvertex 1 1 0\n"
        "vertex 0 1 0\nendloop\nendfacet\nendsolid t\n")
    tris = [((0, 0, 0), (1, 0, 0), (0, 1, 0)), ((1, 0, 0), (1, 1, 0), (0, 1, 0))]
    body = b"".join(struct.pack("<3f", 0, 0, 1) + b"".join(struct.pack("<3f", *v) for v in t) + b"\0\0"
                    for t in tris)
    put("stl", "binary.stl", b"binary seed".ljust(80, b" ") + struct.pack("<I", len(tris)) + body)


def conf():
    put("conf", "bun.conf", "camera -0.0172 -0.0936 -0.734  -0.0461723 0.970603 -0.235889 0.0124573\n"
        "bmesh bun000.ply 0 0 0 0 0 0 1\n"
        "bmesh bun045.ply -0.0520211 -0.000383981 -0.0109223 0.00548449 -0.294635 -0.0038555 0.955586\n")
    put("conf", "names.conf", "bmesh scan 1 2 3 0 0 0 1\r\n\r\nbmesh other.ply 0 0 0 0.7071 0 0 0.7071\n")


def project():
    put("project", "minimal.yaml", "name: demo\nscans:\n  - a.ply\n  - ./sub/../b.xyz\n")
    put("project", "full.yaml",
        "name: demo\nworkspace: ../out//ws\nunits: mm\nthreads: 3\nseed: 42\n"
        "scans: [a.ply, {file: b.xyz, name: bee, pose: {matrix: [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]}}]\n"
        "ground_truth: poses.conf\nreference_mesh: a.ply\n"
        "stages:\n  test:\n    iterations: 12\n    radius: 0.5\n    mode: accurate\n"
        "    enabled: false\n    weight: 2\n    label: x\n    up: [0, 1, 0]\n")
    put("project", "folder.yaml", "name: demo\nscans:\n  directory: scans\n  glob: \"*.ply\"\n"
        "initial_poses: ${S2M_FUZZ_UNSET:-poses.conf}\nstages:\n  test:\n    radius: auto\n")
    put("project", "quaternion.yaml", "name: q\nscans:\n  - file: a.ply\n    pose: {translation: [1, 2, 3], quaternion: [0, 0, 0, 1]}\n"
        "  - b.xyz\n")
    put("project", "bad.yaml", "name: [demo]\nthreads: many\nseed: -1\nscans: [a.ply, missing.ply]\n"
        "stages:\n  test:\n    iteratons: 5\n    radius: -0.1\n  nope: {}\n")


def pairs():
    I = "[[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]"
    m6 = "\n" + "".join("      - [%s]\n" % ", ".join("1" if r == c else "0" for c in range(6)) for r in range(6))
    put("pairs", "initial.yaml", "stage: initial_alignment\nresolution: 0.001\npairs:\n"
        "  - source: a\n    target: b\n    accepted: true\n    method: fpfh\n    transform: %s\n"
        "    fitness: 0.5\n    inlier_rmse: 0.001\n    inliers: 10\n    overlap: 0.4\n"
        "  - source: b\n    target: c\n    accepted: false\n    reason: no overlap\n    transform: %s\n" % (I, I))
    put("pairs", "icp.yaml", "stage: pairwise_icp\npairs:\n"
        "  - source: a\n    target: b\n    accepted: true\n    method: point_to_plane\n    transform: %s\n"
        "    iterations: 7\n    converged: true\n    termination: small step\n    information:%s"
        "    plane_information:%s    degenerate: true\n"
        "    constraint: {translation_ratio: 0.01, rotation_ratio: 0.5, translation_weakest: [1, 0, 0],"
        " rotation_weakest: [0, 0, 1], centre: [0, 0, 0]}\n"
        "    weak_directions:\n      - {kind: translation, direction: [1, 0, 0], ratio: 0.01, motion: [0, 0, 0, 1, 0, 0]}\n"
        "    error_trace: [0.1, 0.01, 0.001]\n" % (I, m6, m6))


def manifest():
    put("manifest", "manifest.yaml",
        "scan2mesh_manifest: 1\nproject: demo\nstages:\n  preprocess:\n    status: done\n    version: 0.1.0\n"
        "    config_digest: abc\n    inputs: {scans/a.ply: 01ab}\n    outputs: {work/a.ply: 02cd}\n"
        "    started: 2026-01-01T00:00:00Z\n    wall_seconds: 1.5\n    cpu_seconds: 2\n    peak_rss_mb: 10\n"
        "    summary: [kept 10 points]\n    metrics: {points: 10, list: [1, 2]}\n"
        "  surface:\n    status: failed\n    message: no points\n")
    put("manifest", "wrong_format.yaml", "scan2mesh_manifest: 99\n")


for f in (ply, pcd, xyz, kitti, las, ptx, pts, mesh, conf, project, pairs, manifest):
    f()
