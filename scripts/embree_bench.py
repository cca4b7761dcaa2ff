"""Bench only: Embree (Open3D's RaycastingScene) on the ray grids of host-gen's cast_grid.

Loads an OBJ written by `host-gen export-mesh` (already in the target frame), builds the
same orthographic grids as `Scene::cast_grid` (el 17, az 0:2:358; the IG grid and the
refine-2 SAL grid) and times `cast_rays` on 1 and 2 threads. Prints rays per second per
thread, medians of RUNS. Given `ig_bench --json` output and the target's name, also
prints host-gen's z-buffer cells per second per thread on the same grids and the ratio.
Usage: python3 embree_bench.py MESH.obj [RUNS] [IG_BENCH.json TARGET]
"""

import json
import math
import sys
import time

import numpy as np
import open3d as o3d


def load_obj(path):
    verts, tris = [], []
    with open(path) as f:
        for line in f:
            p = line.split()
            if not p:
                continue
            if p[0] == "v":
                verts.append([float(x) for x in p[1:4]])
            elif p[0] == "f":
                idx = [int(x.split("/")[0]) - 1 for x in p[1:]]
                for k in range(1, len(idx) - 1):
                    tris.append([idx[0], idx[k], idx[k + 1]])
    return np.array(verts, dtype=np.float64), np.array(tris, dtype=np.int64)


def grid(verts, az, el, refine, pitch=0.2, scale=0.7):
    """The rays of Scene::cast_grid (raycast.rs: grid_rays), as an (N, 6) float32 array."""
    ph, th = math.radians(az), math.radians(el)
    s = np.array([math.cos(th) * math.cos(ph), math.cos(th) * math.sin(ph), math.sin(th)])
    v = np.array([-math.sin(ph), math.cos(ph), 0.0])
    n = np.cross(s, v)
    g_v = scale * pitch / refine
    g_n = g_v * math.sin(th)
    lo, hi = verts.min(axis=0), verts.max(axis=0)
    corners = np.array([[(lo, hi)[k & 1][0], (lo, hi)[(k >> 1) & 1][1], (lo, hi)[(k >> 2) & 1][2]] for k in range(8)])

    def span(axis, g):
        x = corners @ axis
        k0 = math.floor(x.min() / g - 0.5) - 1
        k1 = math.ceil(x.max() / g - 0.5) + 1
        return k0, k1 - k0 + 1

    iv0, nv = span(v, g_v)
    in0, nn = span(n, g_n)
    centre, radius = (lo + hi) / 2, np.linalg.norm(hi - lo) / 2
    back = centre @ s + radius + 1.0
    a = (iv0 + np.arange(nv) + 0.5) * g_v
    b = (in0 + np.arange(nn) + 0.5) * g_n
    origins = b[:, None, None] * n + a[None, :, None] * v + back * s
    rays = np.empty((nn * nv, 6), dtype=np.float32)
    rays[:, :3] = origins.reshape(-1, 3)
    rays[:, 3:] = -s
    return rays


def main():
    path = sys.argv[1]
    runs = int(sys.argv[2]) if len(sys.argv) > 2 else 5
    verts, tris = load_obj(path)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(verts.astype(np.float32)), o3d.core.Tensor(tris.astype(np.uint32)))
    ours = {}
    if len(sys.argv) > 4:
        with open(sys.argv[3]) as f:
            t = json.load(f)["targets"][sys.argv[4]]
        ours = {"IG": t["cells_per_s_1t"], "SAL refine-2": t["sal_cells_per_s_1t"]}
    for name, refine in (("IG", 1), ("SAL refine-2", 2)):
        embree_1t = None
        grids = [o3d.core.Tensor(grid(verts, 2.0 * k, 17.0, refine)) for k in range(180)]
        cells = sum(g.shape[0] for g in grids)
        for threads in (1, 2):
            times = []
            for _ in range(runs):
                t = time.perf_counter()
                hits = 0
                for g in grids:
                    r = scene.cast_rays(g, nthreads=threads)
                    hits += int(np.isfinite(r["t_hit"].numpy()).sum())
                times.append(time.perf_counter() - t)
            med = sorted(times)[len(times) // 2]
            if threads == 1:
                embree_1t = cells / med
            print(
                f"{path}: {name} grid, 180 looks at el 17, {cells // 180} rays/look, {hits // 180} hits/look: "
                f"{threads} thread(s) {med:.4f} s = {cells / med / 1e6:.2f} M rays/s = {cells / med / threads / 1e6:.2f} M rays/s per thread"
            )
        if name in ours:
            print(
                f"host-gen z-buffer, {name} grid, one thread (ig_bench, same command): {ours[name] / 1e6:.2f} M cells/s "
                f"= {ours[name] / embree_1t:.2f}x Embree's rays/s on one thread"
            )


if __name__ == "__main__":
    main()
