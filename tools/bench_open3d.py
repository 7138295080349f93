#!/usr/bin/python3
"""Open3D's equivalent of the scan2mesh pipeline on a scan2mesh project, timed per stage, with the
same accuracy measures for both sides. Used by `tools/bench --compare open3d`; a benchmark only.

  /usr/bin/python3 tools/bench_open3d.py PROJECT.yaml --resolution R --voxel-size V
      [--threads N] [--out DIR] [--json FILE] [--ours WORKSPACE] [--samples 200000]
  /usr/bin/python3 tools/bench_open3d.py report --ours-tsv RESULTS.tsv RUN1.json [RUN2.json ...]
  /usr/bin/python3 tools/bench_open3d.py surface PROJECT.yaml --scan2mesh BIN [--runs 3] [--depth 9]
      [--threads N] [--json FILE]

`surface`: our surface stage against Open3D's Poisson on the same merged points (the stage's
surface/merged.ply), runs interleaved; both meshes against the project's reference_mesh (the true
surface: distance of mesh samples to it) and against the raw scan points under the ground truth
(completeness per range band of the points' range from their own sensor).

Needs Debian's python3-open3d (0.16) for the system python. R and V are the project resolution and
the voxel size scan2mesh's preprocess used (its workspace's preprocess/summary.yaml), so both
sides work at the same lengths. The parameter mapping is documented in docs/benchmarks.md
("Side by side with Open3D"). Prints one JSON object (stdout, or --json FILE).
"""
import argparse
import glob
import json
import math
import os
import re
import sys
import time

try:
    import numpy as np
    import open3d as o3d
except ImportError as e:  # pragma: no cover
    sys.exit("bench_open3d: %s (run with /usr/bin/python3; Debian package python3-open3d)" % e)

reg = o3d.pipelines.registration


def fail(msg):
    print("bench_open3d: " + msg, file=sys.stderr)
    sys.exit(1)


def log(msg):
    print("bench_open3d: " + msg, file=sys.stderr, flush=True)


# ---------------------------------------------------------------------------------------------
# The project file: only the fields needed here.

def expand(value, base_dir):
    """${VAR:-default} / ${VAR} / $VAR as scan2mesh expands them; relative paths from the file."""
    def sub(m):
        name, default = m.group(1) or m.group(3), m.group(2)
        v = os.environ.get(name, "")
        return v if v else (default or "")
    value = re.sub(r"\$\{([A-Za-z_][A-Za-z0-9_]*)(?::-([^}]*))?\}|\$([A-Za-z_][A-Za-z0-9_]*)", sub, str(value))
    if value and not os.path.isabs(value):
        value = os.path.normpath(os.path.join(base_dir, value))
    return value


def minimal_yaml(text):
    """Top-level `key: value` and one nested mapping level: enough for the fields read here."""
    out, section = {}, None
    for raw in text.splitlines():
        line = raw.split(" #")[0].rstrip() if not raw.lstrip().startswith("#") else ""
        if not line.strip():
            continue
        indent = len(line) - len(line.lstrip())
        key, _, val = line.strip().partition(":")
        val = val.strip().strip('"').strip("'")
        if indent == 0:
            section = None
            if val:
                out[key] = val
            else:
                out[key] = {}
                section = key
        elif section is not None and indent <= 2 and isinstance(out[section], dict):
            out[section][key] = val if val else {}
    return out


def read_project(path):
    try:
        text = open(path).read()
    except OSError as e:
        fail("cannot read project %s: %s" % (path, e.strerror))
    try:
        import yaml
        doc = yaml.safe_load(text)
    except ImportError:
        doc = minimal_yaml(text)
    except Exception as e:
        fail("cannot parse project %s: %s" % (path, str(e).splitlines()[0]))
    base = os.path.dirname(os.path.abspath(path))
    scans = doc.get("scans") or {}
    if isinstance(scans, list):  # files, or {file: PATH, name: NAME, pose: POSE}, in project order
        files = [expand(e["file"] if isinstance(e, dict) else e, base) for e in scans]
        missing = [f for f in files if not os.path.isfile(f)]
        if missing:
            fail("project %s: scan file %s not found" % (path, missing[0]))
    elif isinstance(scans, dict) and "directory" in scans:
        directory = expand(scans["directory"], base)
        pattern = scans.get("glob", "*.ply")
        files = sorted(glob.glob(os.path.join(directory, pattern)))
        if not files:
            fail("project %s: no scans match %s" % (path, os.path.join(directory, pattern)))
    else:
        fail("project %s: scans must be a list or {directory, glob}" % path)
    # The Open3D side maps scan2mesh's default options; say so when the project changes others.
    for stage, opts in (doc.get("stages") or {}).items():
        for k in (opts or {}):
            if (stage, k) not in (("preprocess", "voxel_size"), ("export", "formats"), ("export", "ply_binary")):
                log("warning: the project sets %s.%s; the Open3D side still maps scan2mesh's defaults" % (stage, k))
    gt = doc.get("ground_truth")
    return {
        "files": files,
        "ground_truth": expand(gt, base) if gt else None,
        "units": str(doc.get("units", "")),
        "seed": int(doc.get("seed", 1) or 1),
    }


# ---------------------------------------------------------------------------------------------
# Poses: Stanford .conf, `bmesh FILE tx ty tz qx qy qz qw`, p_world = R(q)^T p + t.

def quat_matrix(x, y, z, w):
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def read_conf(path):
    poses = {}
    try:
        lines = open(path).read().splitlines()
    except OSError as e:
        fail("cannot read poses %s: %s" % (path, e.strerror))
    for line in lines:
        f = line.split()
        if len(f) == 9 and f[0] == "bmesh":
            v = [float(x) for x in f[2:]]
            p = np.eye(4)
            p[:3, :3] = quat_matrix(*v[3:7]).T
            p[:3, 3] = v[0:3]
            poses[os.path.basename(f[1])] = p
    return poses


def rotation_deg(r):
    return math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(r) - 1.0) / 2.0))))


def median(values):
    return float(np.median(values)) if len(values) else None


def pose_errors(names, estimate, truth):
    """As `scan2mesh evaluate`: E_i = P0^-1 Pi for truth and estimate, errors of scans 1..n-1."""
    rot, trans, per_scan = [], [], {}
    for i, n in enumerate(names):
        if i == 0:
            continue
        if estimate.get(n) is None or estimate.get(names[0]) is None:
            per_scan[n] = None
            continue
        t = np.linalg.inv(truth[names[0]]) @ truth[n]
        s = np.linalg.inv(estimate[names[0]]) @ estimate[n]
        d = np.linalg.inv(t) @ s
        per_scan[n] = [rotation_deg(d[:3, :3]), float(np.linalg.norm(s[:3, 3] - t[:3, 3]))]
        rot.append(per_scan[n][0])
        trans.append(per_scan[n][1])
    return {"registered": len(rot) + 1, "scans": len(names),
            "rotation_deg": {"median": median(rot), "max": max(rot) if rot else None},
            "translation": {"median": median(trans), "max": max(trans) if trans else None},
            "per_scan": per_scan}


# ---------------------------------------------------------------------------------------------
# Mesh accuracy and completeness against the raw scans under the ground truth.

def exact_distances(mesh, points):
    """Exact point-to-triangle distances (RaycastingScene.compute_distance), run in a forked
    child: Debian's build keeps Eigen's assertions, and one of them (AlignedVector3) aborted the
    process on a depth-9 Poisson mesh with degenerate triangles. None when the child fails."""
    v = np.asarray(mesh.vertices, dtype=np.float32)
    t = np.asarray(mesh.triangles, dtype=np.uint32)
    rfd, wfd = os.pipe()
    pid = os.fork()
    if pid == 0:  # child: compute, write raw float32 distances, exit without cleanup
        os.close(rfd)
        try:
            scene = o3d.t.geometry.RaycastingScene()
            scene.add_triangles(o3d.core.Tensor(v), o3d.core.Tensor(t))
            d = scene.compute_distance(o3d.core.Tensor(points.astype(np.float32))).numpy()
            data = np.ascontiguousarray(d, dtype=np.float32).tobytes()
            view = memoryview(data)
            while view:
                view = view[os.write(wfd, view):]
            os._exit(0)
        except BaseException:
            os._exit(3)
    os.close(wfd)
    chunks = []
    with os.fdopen(rfd, "rb") as f:
        while True:
            b = f.read(1 << 20)
            if not b:
                break
            chunks.append(b)
    _, status = os.waitpid(pid, 0)
    data = b"".join(chunks)
    if status != 0 or len(data) != 4 * len(points):
        return None
    return np.frombuffer(data, dtype=np.float32).astype(np.float64)


def mesh_metrics(mesh, to_truth, reference, tolerance, samples):
    """The mesh, moved into the ground truth's frame, against the raw scan points under the ground
    truth: accuracy = `samples` area-uniform surface samples -> nearest reference point;
    completeness = each reference point -> the mesh surface (exact; dense samples as fallback)."""
    m = o3d.geometry.TriangleMesh(mesh)
    m.transform(to_truth)
    # Zero-area and duplicate elements carry no surface; they only trip the distance query.
    m.remove_duplicated_vertices()
    m.remove_degenerate_triangles()
    m.remove_unreferenced_vertices()
    s = m.sample_points_uniformly(number_of_points=samples)
    acc = np.asarray(s.compute_point_cloud_distance(reference))
    ref = np.asarray(reference.points)
    comp = exact_distances(m, ref)
    method = "exact point-to-triangle (RaycastingScene.compute_distance)"
    if comp is None:
        dense = m.sample_points_uniformly(number_of_points=max(2000000, 10 * samples))
        comp = np.asarray(reference.compute_point_cloud_distance(dense))
        method = "nearest of %d surface samples (exact query failed)" % len(dense.points)
    return {
        "vertices": len(m.vertices), "faces": len(m.triangles),
        "accuracy": {"mean": float(acc.mean()), "median": float(np.median(acc)),
                     "p95": float(np.percentile(acc, 95)), "max": float(acc.max()),
                     "within": float((acc <= tolerance).mean())},
        "completeness": {"mean": float(comp.mean()), "median": float(np.median(comp)),
                         "within": float((comp <= tolerance).mean()), "method": method},
    }


def metric_tolerance(units, resolution):
    per_m = {"m": 1.0, "dm": 10.0, "cm": 100.0, "mm": 1000.0, "um": 1e6}
    return (0.001 * per_m[units], "1 mm") if units in per_m else (2 * resolution, "2 x resolution")


# ---------------------------------------------------------------------------------------------

class Timer:
    def __init__(self):
        self.stages = {}

    def run(self, name, fn):
        w, c = time.perf_counter(), time.process_time()
        out = fn()
        self.stages[name] = {"wall_seconds": time.perf_counter() - w, "cpu_seconds": time.process_time() - c}
        log("%-22s %7.2f s" % (name, self.stages[name]["wall_seconds"]))
        return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("project")
    ap.add_argument("--resolution", type=float, required=True, help="project resolution (scan units)")
    ap.add_argument("--voxel-size", type=float, required=True, help="preprocess voxel size (scan units)")
    ap.add_argument("--threads", type=int, default=0, help="0 = all cores (OMP_NUM_THREADS is set by the caller)")
    ap.add_argument("--out", default="", help="folder for the meshes (default: none written)")
    ap.add_argument("--json", default="", help="write the JSON here instead of stdout")
    ap.add_argument("--ours", default="", help="a scan2mesh workspace whose mesh to measure the same way")
    ap.add_argument("--samples", type=int, default=200000)
    ap.add_argument("--depths", default="8,9")
    ap.add_argument("--no-accuracy", action="store_true")
    a = ap.parse_args()
    if a.resolution <= 0 or a.voxel_size <= 0:
        fail("--resolution and --voxel-size must be positive")
    depths = [int(d) for d in a.depths.split(",") if d]

    project = read_project(a.project)
    names = [os.path.splitext(os.path.basename(f))[0] for f in project["files"]]
    R, V = a.resolution, a.voxel_size
    threads = a.threads if a.threads > 0 else -1
    if hasattr(o3d.utility, "random"):
        o3d.utility.random.seed(project["seed"])
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)

    # Lengths, as scan2mesh's defaults resolve them.
    normal_radius = 8 * R         # preprocess normal_radius auto*8, normal_neighbors 20
    key_voxel = 2 * R             # initial_alignment keypoint_voxel auto*2
    feature_radius = 10 * R       # initial_alignment feature_radius auto*10
    ransac_dist = 3 * R           # initial_alignment max_correspondence_distance auto*3
    icp_dist = 3 * R              # pairwise_icp max_correspondence_distance auto*3
    timer = Timer()

    # -- preprocess ----------------------------------------------------------------------------
    raw_counts = []

    def preprocess():
        clouds = []
        for f in project["files"]:
            pcd = o3d.io.read_point_cloud(f)
            if len(pcd.points) == 0:
                fail("Open3D read no points from %s" % f)
            pcd = pcd.remove_non_finite_points()
            raw_counts.append(len(pcd.points))
            pcd, _ = pcd.remove_statistical_outlier(nb_neighbors=16, std_ratio=3.0)
            pcd = pcd.voxel_down_sample(V)
            pcd.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=normal_radius, max_nn=20))
            # Toward the scanner: the Cyberware scans look along +z of their own frame (the scan
            # origin lies inside the bunny, so orienting toward (0,0,0) would flip ~90 %).
            pcd.orient_normals_to_align_with_direction(np.array([0.0, 0.0, 1.0]))
            clouds.append(pcd)
        return clouds
    clouds = timer.run("preprocess", preprocess)

    # -- initial alignment: FPFH + RANSAC on every pair ----------------------------------------
    candidates = [(j, i) for i in range(len(names)) for j in range(i + 1, len(names))]  # (source, target)

    def initial_alignment():
        keys, feats = [], []
        for c in clouds:
            k = c.voxel_down_sample(key_voxel)  # normals averaged and renormalised
            keys.append(k)
            feats.append(reg.compute_fpfh_feature(
                k, o3d.geometry.KDTreeSearchParamHybrid(radius=feature_radius, max_nn=100)))
        out = {}
        for s, t in candidates:
            r = reg.registration_ransac_based_on_feature_matching(
                keys[s], keys[t], feats[s], feats[t], True, ransac_dist,
                reg.TransformationEstimationPointToPoint(False), 3,
                [reg.CorrespondenceCheckerBasedOnEdgeLength(0.9),
                 reg.CorrespondenceCheckerBasedOnDistance(ransac_dist)],
                reg.RANSACConvergenceCriteria(100000, 0.999))
            T = np.asarray(r.transformation)
            accepted = False
            share = 0.0
            if np.trace(T) != 4.0:
                info = reg.get_information_matrix_from_point_clouds(keys[s], keys[t], ransac_dist, T)
                share = info[5, 5] / min(len(keys[s].points), len(keys[t].points))
                accepted = share >= 0.3
            out[(s, t)] = {"transform": T, "accepted": bool(accepted), "share": float(share),
                           "fitness": float(r.fitness)}
        return out
    ransac = timer.run("initial_alignment", initial_alignment)
    accepted = [p for p in candidates if ransac[p]["accepted"]]

    # -- pairwise ICP: point-to-plane on the accepted pairs ------------------------------------
    def pairwise_icp():
        out = {}
        for s, t in accepted:
            r = reg.registration_icp(
                clouds[s], clouds[t], icp_dist, ransac[(s, t)]["transform"],
                reg.TransformationEstimationPointToPlane(),
                reg.ICPConvergenceCriteria(relative_fitness=1e-6, relative_rmse=1e-6, max_iteration=50))
            T = np.asarray(r.transformation)
            info = reg.get_information_matrix_from_point_clouds(clouds[s], clouds[t], icp_dist, T)
            out[(s, t)] = {"transform": T, "information": info, "fitness": float(r.fitness),
                           "rmse": float(r.inlier_rmse), "inliers": len(r.correspondence_set)}
        return out
    icp = timer.run("pairwise_icp", pairwise_icp)

    # -- global relaxation: pose graph from a maximum spanning tree ----------------------------
    tree_edges = set()

    def global_relaxation():
        n = len(names)
        poses = [None] * n
        poses[0] = np.eye(4)
        # Prim from scan 0, weight fitness x inliers (scan2mesh's spanning_tree_poses).
        while True:
            best = None
            for (s, t), e in icp.items():
                if (poses[s] is None) == (poses[t] is None):
                    continue
                w = e["fitness"] * e["inliers"]
                if best is None or w > best[0]:
                    best = (w, s, t)
            if best is None:
                break
            _, s, t = best
            T = icp[(s, t)]["transform"]      # p_t = T p_s; pose: scan -> world
            if poses[t] is not None:
                poses[s] = poses[t] @ T
            else:
                poses[t] = poses[s] @ np.linalg.inv(T)
            tree_edges.add((s, t))
        graph = reg.PoseGraph()
        index = {}
        for i in range(n):
            if poses[i] is not None:
                index[i] = len(graph.nodes)
                graph.nodes.append(reg.PoseGraphNode(poses[i]))
        for (s, t), e in icp.items():
            if s in index and t in index:
                graph.edges.append(reg.PoseGraphEdge(index[s], index[t], e["transform"], e["information"],
                                                     uncertain=(s, t) not in tree_edges))
        option = reg.GlobalOptimizationOption(max_correspondence_distance=icp_dist, edge_prune_threshold=0.25,
                                              preference_loop_closure=5.0, reference_node=0)
        reg.global_optimization(graph, reg.GlobalOptimizationLevenbergMarquardt(),
                                reg.GlobalOptimizationConvergenceCriteria(), option)
        result = [None] * n
        for i, k in index.items():
            result[i] = np.asarray(graph.nodes[k].pose)
        return result, len(graph.edges)
    (poses, edges_kept) = timer.run("global_relaxation", global_relaxation)
    reg_total = sum(timer.stages[k]["wall_seconds"] for k in
                    ("preprocess", "initial_alignment", "pairwise_icp", "global_relaxation"))

    # -- surface: Poisson on the merged clouds, depth 8 and 9 ----------------------------------
    def merge():
        merged = o3d.geometry.PointCloud()
        for c, p in zip(clouds, poses):
            if p is not None:
                merged += o3d.geometry.PointCloud(c).transform(p)
        return merged
    merged = timer.run("surface_merge", merge)
    meshes = {}
    for d in depths:
        def poisson(d=d):
            mesh, dens = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(merged, depth=d, n_threads=threads)
            dens = np.asarray(dens)
            mesh.remove_vertices_by_mask(dens < np.quantile(dens, 0.01))  # the tutorial's trim
            return mesh
        meshes[d] = timer.run("surface_depth%d" % d, poisson)
        if a.out:
            os.makedirs(a.out, exist_ok=True)
            o3d.io.write_triangle_mesh(os.path.join(a.out, "mesh_depth%d.ply" % d), meshes[d])
    if a.out:
        with open(os.path.join(a.out, "poses.conf"), "w") as f:
            for n, p in zip(names, poses):
                if p is None:
                    continue
                # p = [R^T | t] in the .conf convention: q is the quaternion of R = p[:3,:3]^T.
                rm = p[:3, :3].T
                w = math.sqrt(max(0.0, 1 + rm[0, 0] + rm[1, 1] + rm[2, 2])) / 2
                if w > 1e-6:
                    x, y, z = (rm[2, 1] - rm[1, 2]) / (4 * w), (rm[0, 2] - rm[2, 0]) / (4 * w), (rm[1, 0] - rm[0, 1]) / (4 * w)
                else:  # 180 degrees: largest diagonal element
                    i = int(np.argmax(np.diag(rm)))
                    j, k = (i + 1) % 3, (i + 2) % 3
                    v = np.zeros(3)
                    v[i] = math.sqrt(max(0.0, 1 + rm[i, i] - rm[j, j] - rm[k, k])) / 2
                    v[j] = (rm[j, i] + rm[i, j]) / (4 * v[i])
                    v[k] = (rm[k, i] + rm[i, k]) / (4 * v[i])
                    w = (rm[k, j] - rm[j, k]) / (4 * v[i])
                    x, y, z = v
                f.write("bmesh %s.ply %.17g %.17g %.17g %.17g %.17g %.17g %.17g\n" % ((n,) + tuple(p[:3, 3]) + (x, y, z, w)))

    result = {
        "open3d_version": o3d.__version__,
        "threads": a.threads,
        "omp_num_threads": os.environ.get("OMP_NUM_THREADS", ""),
        "resolution": R, "voxel_size": V,
        "lengths": {"normal_radius": normal_radius, "keypoint_voxel": key_voxel, "feature_radius": feature_radius,
                    "ransac_distance": ransac_dist, "icp_distance": icp_dist},
        "scans": names,
        "points": {"raw": int(sum(raw_counts)), "preprocessed": int(sum(len(c.points) for c in clouds)),
                   "merged": len(merged.points)},
        "pairs": {"candidates": len(candidates), "ransac_accepted": len(accepted),
                  "tree_edges": len(tree_edges), "edges_after_pruning": edges_kept,
                  "accepted": ["%s->%s" % (names[s], names[t]) for s, t in accepted]},
        "stages": timer.stages,
        "registration_wall_seconds": reg_total,
        "meshes": {str(d): {"vertices": len(m.vertices), "faces": len(m.triangles)} for d, m in meshes.items()},
    }

    # -- accuracy against the ground truth (not timed as a stage) ------------------------------
    if not a.no_accuracy and project["ground_truth"]:
        t0 = time.perf_counter()
        truth_by_file = read_conf(project["ground_truth"])
        truth = {}
        for n, f in zip(names, project["files"]):
            if os.path.basename(f) not in truth_by_file:
                fail("ground truth %s has no pose for %s" % (project["ground_truth"], os.path.basename(f)))
            truth[n] = truth_by_file[os.path.basename(f)]
        tolerance, rule = metric_tolerance(project["units"], R)
        reference = o3d.geometry.PointCloud()
        for n, f in zip(names, project["files"]):
            reference += o3d.io.read_point_cloud(f).remove_non_finite_points().transform(truth[n])
        est = {n: p for n, p in zip(names, poses)}
        pair_err = {}
        for (s_, t_), e in icp.items():  # p_t = T p_s against truth[t]^-1 truth[s]
            d = np.linalg.inv(np.linalg.inv(truth[names[t_]]) @ truth[names[s_]]) @ e["transform"]
            pair_err["%s->%s" % (names[s_], names[t_])] = [rotation_deg(d[:3, :3]), float(np.linalg.norm(d[:3, 3]))]
        acc = {"tolerance": tolerance, "tolerance_rule": rule, "reference_points": len(reference.points),
               "samples": a.samples,
               "open3d": {"poses": pose_errors(names, est, truth), "pairs_after_icp": pair_err,
                          "pairs_over_5_deg": sorted(k for k, v in pair_err.items() if v[0] > 5)}}
        if poses[0] is not None:
            to_truth = truth[names[0]] @ np.linalg.inv(poses[0])
            for d, m in meshes.items():
                acc["open3d"]["mesh_depth%d" % d] = mesh_metrics(m, to_truth, reference, tolerance, a.samples)
        if a.ours:
            mesh_file = os.path.join(a.ours, "surface", "mesh.ply")
            conf = os.path.join(a.ours, "global_relaxation", "poses.conf")
            if not (os.path.isfile(mesh_file) and os.path.isfile(conf)):
                fail("workspace %s has no surface/mesh.ply and global_relaxation/poses.conf" % a.ours)
            ours_by_file = read_conf(conf)
            ours = {n: ours_by_file.get(os.path.basename(f)) for n, f in zip(names, project["files"])}
            acc["scan2mesh"] = {"poses": pose_errors(names, ours, truth)}
            if ours[names[0]] is not None:
                m = o3d.io.read_triangle_mesh(mesh_file)
                to_truth = truth[names[0]] @ np.linalg.inv(ours[names[0]])
                acc["scan2mesh"]["mesh"] = mesh_metrics(m, to_truth, reference, tolerance, a.samples)
        acc["seconds"] = time.perf_counter() - t0
        result["accuracy"] = acc

    text = json.dumps(result, indent=1)
    if a.json:
        with open(a.json, "w") as f:
            f.write(text + "\n")
    else:
        print(text)

# ---------------------------------------------------------------------------------------------
# `report`: the side-by-side table of tools/bench --compare open3d.

REG_STAGES = ("preprocess", "initial_alignment", "pairwise_icp", "global_relaxation")


def report_main(argv):
    ap = argparse.ArgumentParser(prog="bench_open3d.py report")
    ap.add_argument("--ours-tsv", required=True, help="tools/bench results: run, stage, wall, cpu, peak MB")
    ap.add_argument("--ours-workspace", default="", help="workspace of run 1 (pair counts)")
    ap.add_argument("--units", default="")
    ap.add_argument("--json-out", default="")
    ap.add_argument("runs", nargs="+", help="bench_open3d.py JSON of each run, in run order")
    a = ap.parse_args(argv)
    ours = {}
    try:
        for line in open(a.ours_tsv):
            f = line.split("\t")
            if len(f) >= 3 and f[2].strip():
                ours.setdefault(f[1], {})[int(f[0])] = float(f[2])
    except (OSError, ValueError) as e:
        fail("cannot read %s: %s" % (a.ours_tsv, e))
    o3 = []
    for path in a.runs:
        try:
            o3.append(json.load(open(path)))
        except (OSError, ValueError) as e:
            fail("cannot read %s: %s" % (path, e))
    runs = sorted({r for st in ours.values() for r in st})

    def our_total(r):
        return sum(ours[s][r] for s in REG_STAGES if s in ours and r in ours[s])

    def o3_wall(j, name):
        return j["stages"][name]["wall_seconds"] if name in j["stages"] else None

    rows = []
    for s in REG_STAGES:
        rows.append((s, [ours.get(s, {}).get(r) for r in runs], [o3_wall(j, s) for j in o3]))
    rows.append(("registration (4 stages)", [our_total(r) for r in runs], [j["registration_wall_seconds"] for j in o3]))
    for d in (8, 9):
        key = "surface_depth%d" % d
        if all(key in j["stages"] for j in o3):
            rows.append(("surface vs Poisson d%d" % d, [ours.get("surface", {}).get(r) for r in runs],
                         [o3_wall(j, "surface_merge") + o3_wall(j, key) for j in o3]))

    def med(v):
        v = [x for x in v if x is not None]
        return float(np.median(v)) if v else None

    def fmt(x, spec="%.2f"):
        return "—" if x is None else spec % x

    j0 = o3[0]
    print("side by side with Open3D %s: %d run(s) each, interleaved; threads %s (OMP_NUM_THREADS=%s, "
          "OMP_WAIT_POLICY=%s); wall s, median over runs"
          % (j0["open3d_version"], len(o3), j0["threads"], j0["omp_num_threads"] or "unset",
             os.environ.get("OMP_WAIT_POLICY", "unset")))
    print("  %-26s %10s %10s %10s" % ("stage", "scan2mesh", "Open3D", "us/Open3D"))
    table = []
    for name, us, them in rows:
        mu, mt = med(us), med(them)
        ratio = mu / mt if mu is not None and mt else None
        print("  %-26s %10s %10s %10s" % (name, fmt(mu), fmt(mt), fmt(ratio)))
        table.append({"stage": name, "scan2mesh_wall_seconds": us, "open3d_wall_seconds": them,
                      "scan2mesh_median": mu, "open3d_median": mt, "ratio": ratio})

    scale, unit = (1000.0 * {"m": 1, "dm": 0.1, "cm": 0.01, "mm": 0.001, "um": 1e-6}[a.units], "mm") \
        if a.units in ("m", "dm", "cm", "mm", "um") else (1.0, "scan units")
    acc = j0.get("accuracy")
    out = {"open3d_version": j0["open3d_version"], "runs": len(o3), "stages": table}
    if acc:
        cols = []
        if "scan2mesh" in acc:
            cols.append(("scan2mesh", acc["scan2mesh"]["poses"], acc["scan2mesh"].get("mesh")))
        for d in (8, 9):
            if "mesh_depth%d" % d in acc["open3d"]:
                cols.append(("Open3D d%d" % d, acc["open3d"]["poses"], acc["open3d"]["mesh_depth%d" % d]))
        print("  accuracy (run 1) against the ground truth: poses of the %d scans after the first, relative "
              "to it; mesh: %d samples -> %d raw scan points, tolerance %s"
              % (acc["open3d"]["poses"]["scans"] - 1, acc["samples"], acc["reference_points"], acc["tolerance_rule"]))
        print("  %-34s" % "" + "".join("%18s" % c[0] for c in cols))

        def line(label, get):
            vals = []
            for c in cols:
                try:
                    vals.append(get(c))
                except (TypeError, KeyError):
                    vals.append("—")
            print("  %-34s" % label + "".join("%18s" % v for v in vals))
        line("pose rotation median / max deg", lambda c: "%.3f / %.3f" % (c[1]["rotation_deg"]["median"], c[1]["rotation_deg"]["max"]))
        line("pose translation median / max %s" % unit,
             lambda c: "%.3f / %.3f" % (c[1]["translation"]["median"] * scale, c[1]["translation"]["max"] * scale))
        line("scans registered", lambda c: "%d of %d" % (c[1]["registered"], c[1]["scans"]))
        line("mesh accuracy mean / median %s" % unit,
             lambda c: "%.3f / %.3f" % (c[2]["accuracy"]["mean"] * scale, c[2]["accuracy"]["median"] * scale))
        line("mesh accuracy max %s" % unit, lambda c: "%.3f" % (c[2]["accuracy"]["max"] * scale))
        line("completeness within tolerance", lambda c: "%.2f %%" % (100 * c[2]["completeness"]["within"]))
        line("mesh vertices", lambda c: "%d" % c[2]["vertices"])
        out["accuracy"] = acc
    ours_pairs = None
    if a.ours_workspace:
        try:
            text = open(os.path.join(a.ours_workspace, "pairwise_icp", "pairs.yaml")).read()
            ours_pairs = (text.count("\n    accepted: true"), text.count("\n  - source:"))
        except OSError:
            pass
    p = j0["pairs"]
    wrong = (acc or {}).get("open3d", {}).get("pairs_over_5_deg")
    print("  pairs: scan2mesh %s; Open3D RANSAC accepted %d of %d%s, %d graph edges after pruning"
          % ("%d of %d accepted" % ours_pairs if ours_pairs else "?", p["ransac_accepted"], p["candidates"],
             "" if wrong is None else " (%d off by > 5 deg after ICP%s)" % (len(wrong), ": " + ", ".join(wrong) if wrong else ""),
             p["edges_after_pruning"]))
    if len(o3) > 1 and all("accuracy" in j for j in o3):
        print("  Open3D per run, pose median / max deg: " + ", ".join(
            "%.3f / %.3f" % (j["accuracy"]["open3d"]["poses"]["rotation_deg"]["median"],
                             j["accuracy"]["open3d"]["poses"]["rotation_deg"]["max"]) for j in o3))
    out["open3d_runs"] = o3
    if a.json_out:
        with open(a.json_out, "w") as f:
            json.dump(out, f)


# ---------------------------------------------------------------------------------------------
# `surface`: the surface stage against Open3D's Poisson on the same merged points.

RANGE_BANDS = ((0.0, 5.0), (5.0, 15.0), (15.0, 40.0))  # metres from the point's own sensor


def manifest_number(path, stage, key):
    """One number of one stage from the manifest (our own writer: "  stage:" then "    key: v")."""
    on = False
    for line in open(path):
        if line.rstrip("\n") == "  %s:" % stage:
            on = True
        elif re.match(r"^  [a-z_]+:$", line):
            on = False
        elif on and line.startswith("    %s:" % key):
            return float(line.split()[1])
    fail("%s has no %s.%s" % (path, stage, key))


def surface_main(argv):
    import subprocess
    ap = argparse.ArgumentParser(prog="bench_open3d.py surface")
    ap.add_argument("project")
    ap.add_argument("--scan2mesh", required=True, help="the scan2mesh program")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--depth", type=int, default=9)
    ap.add_argument("--threads", type=int, default=0, help="0 = all cores, both sides")
    ap.add_argument("--samples", type=int, default=200000)
    ap.add_argument("--json", default="")
    a = ap.parse_args(argv)
    project = read_project(a.project)
    doc = minimal_yaml(open(a.project).read())
    base = os.path.dirname(os.path.abspath(a.project))
    if not doc.get("reference_mesh") or not project["ground_truth"]:
        fail("project %s needs reference_mesh and ground_truth" % a.project)
    workspace = expand(doc.get("workspace", "work"), base)
    threads = a.threads if a.threads > 0 else os.cpu_count()
    s2m = [a.scan2mesh]
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)

    def run(args):
        r = subprocess.run(s2m + args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        if r.returncode != 0:
            fail("%s %s failed: %s" % (a.scan2mesh, " ".join(args), r.stderr.strip().splitlines()[-1:]))
    run(["run", "-q", "-j", str(threads), "--until", "global_relaxation", a.project])
    merged_file = os.path.join(workspace, "surface", "merged.ply")
    ours_wall, o3d_wall, o3d_mesh = [], [], None
    for k in range(a.runs):
        run(["run", "-q", "-j", str(threads), "--only", "surface", "--force", a.project])
        ours_wall.append(manifest_number(os.path.join(workspace, "manifest.yaml"), "surface", "wall_seconds"))
        merged = o3d.io.read_point_cloud(merged_file)
        if not merged.has_normals():
            fail("%s has no normals" % merged_file)
        t0 = time.perf_counter()
        mesh, dens = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(merged, depth=a.depth,
                                                                                 n_threads=threads)
        dens = np.asarray(dens)
        mesh.remove_vertices_by_mask(dens < np.quantile(dens, 0.01))  # the tutorial's trim
        o3d_wall.append(time.perf_counter() - t0)
        o3d_mesh = mesh
        log("run %d: surface stage %.2f s, Open3D Poisson depth %d %.2f s" % (k + 1, ours_wall[-1], a.depth, o3d_wall[-1]))

    # Both meshes into the ground truth's frame (the frame of the first scan's true pose).
    names = [os.path.splitext(os.path.basename(f))[0] for f in project["files"]]
    truth_by_file = read_conf(project["ground_truth"])
    ours_by_file = read_conf(os.path.join(workspace, "global_relaxation", "poses.conf"))
    first = os.path.basename(project["files"][0])
    if first not in truth_by_file or first not in ours_by_file:
        fail("no pose for %s in the ground truth or the relaxed poses" % first)
    to_truth = truth_by_file[first] @ np.linalg.inv(ours_by_file[first])
    reference = o3d.io.read_triangle_mesh(expand(doc["reference_mesh"], base))
    # Raw scan points under the ground truth, each with its range from its own sensor (the origin).
    points, ranges = [], []
    for f in project["files"]:
        b = os.path.basename(f)
        if b not in truth_by_file:
            fail("ground truth %s has no pose for %s" % (project["ground_truth"], b))
        q = np.asarray(o3d.io.read_point_cloud(f).points)
        r = np.linalg.norm(q, axis=1)
        keep = np.isfinite(r) & (r > 0)
        q, r = q[keep], r[keep]
        t = truth_by_file[b]
        points.append(q @ t[:3, :3].T + t[:3, 3])
        ranges.append(r)
    points, ranges = np.concatenate(points), np.concatenate(ranges)
    summary = os.path.join(workspace, "preprocess", "summary.yaml")
    resolution = next(float(l.split()[1]) for l in open(summary) if l.startswith("resolution:"))
    tolerance = 2 * resolution

    def measure(mesh):
        m = o3d.geometry.TriangleMesh(mesh)
        m.transform(to_truth)
        m.remove_duplicated_vertices()
        m.remove_degenerate_triangles()
        m.remove_unreferenced_vertices()
        samples = np.asarray(m.sample_points_uniformly(number_of_points=a.samples).points)
        to_surface = exact_distances(reference, samples)
        to_mesh = exact_distances(m, points)
        if to_surface is None or to_mesh is None:
            fail("the exact distance query failed")
        bands = []
        for lo, hi in RANGE_BANDS:
            sel = (ranges >= lo) & (ranges < hi)
            bands.append({"range": [lo, hi], "points": int(sel.sum()),
                          "completeness": float((to_mesh[sel] <= tolerance).mean()) if sel.any() else None})
        return {"vertices": len(m.vertices), "faces": len(m.triangles),
                "to_true_surface": {"mean": float(to_surface.mean()), "median": float(np.median(to_surface)),
                                    "p95": float(np.percentile(to_surface, 95))},
                "completeness": {"all": float((to_mesh <= tolerance).mean()), "bands": bands}}

    ours = measure(o3d.io.read_triangle_mesh(os.path.join(workspace, "surface", "mesh.ply")))
    theirs = measure(o3d_mesh)
    result = {"open3d_version": o3d.__version__, "threads": threads, "runs": a.runs, "depth": a.depth,
              "merged_points": len(o3d.io.read_point_cloud(merged_file).points), "tolerance": tolerance,
              "scan2mesh": dict(ours, wall_seconds=ours_wall), "open3d": dict(theirs, wall_seconds=o3d_wall)}
    mu, mt = float(np.median(ours_wall)), float(np.median(o3d_wall))
    print("surface on %d merged points, %d interleaved runs, %d threads: scan2mesh %.2f s, Open3D Poisson "
          "depth %d %.2f s (median), ratio %.2f" % (result["merged_points"], a.runs, threads, mu, a.depth, mt, mu / mt))
    print("  %-34s %14s %14s" % ("", "scan2mesh", "Open3D d%d" % a.depth))
    print("  %-34s %14d %14d" % ("faces", ours["faces"], theirs["faces"]))
    for key in ("mean", "median", "p95"):
        print("  %-34s %12.1f mm %12.1f mm" % ("distance to the true surface, " + key,
                                               1000 * ours["to_true_surface"][key], 1000 * theirs["to_true_surface"][key]))
    print("  %-34s %13.2f%% %13.2f%%" % ("completeness within %.1f mm" % (1000 * tolerance),
                                          100 * ours["completeness"]["all"], 100 * theirs["completeness"]["all"]))
    for bo, bt in zip(ours["completeness"]["bands"], theirs["completeness"]["bands"]):
        label = "  range %g-%g m (%d points)" % (bo["range"][0], bo["range"][1], bo["points"])
        fmt = lambda v: "%13.2f%%" % (100 * v) if v is not None else "%14s" % "-"
        print("  %-34s %s %s" % (label, fmt(bo["completeness"]), fmt(bt["completeness"])))
    if a.json:
        with open(a.json, "w") as f:
            f.write(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "report":
        report_main(sys.argv[2:])
    elif len(sys.argv) > 1 and sys.argv[1] == "surface":
        surface_main(sys.argv[2:])
    else:
        main()
