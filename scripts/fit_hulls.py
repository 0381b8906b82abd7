#!/usr/bin/env python3
"""Convex hulls of the vendors' collision meshes, per link, for `--geometry hulls` (issue 22).

    python3 scripts/fit_hulls.py ROBOT REFERENCE_DIR [--out robots/hulls/ROBOT.json] [--max-points 96]

Reads the vendor URDF `REFERENCE_DIR/ROBOT/ROBOT.urdf` (every link's <collision> meshes, their
<origin> and scale; `package://NAME/...` is looked up under `REFERENCE_DIR/ROBOT`), moves each
mesh into its link frame and writes, per link, a rounded convex hull that holds the meshes: at
most `--max-points` vertices of their convex hull (qhull, through scipy), chosen greedily (the
vertex farthest outside the hull of those kept so far next), and the radius by which the kept
vertices' hull must grow to hold every mesh vertex (exact point-to-triangle distances), plus
the 0.1 mm the coordinates are rounded to. The planner checks that rounded hull (parry's
round convex polyhedron): a few dozen vertices instead of up to 2 800 make each support query,
and so each exact check, an order of magnitude cheaper. Only these derived points go into the
repository, never the meshes.

Our URDFs (robots/urdf) use the vendors' link frames (the capsule fits, scripts/fit_capsules.py,
were made in them); the script prints how far each mesh stands out of the link's capsules and
stops if that exceeds 5 cm (a frame mismatch would show as decimetres).

Deterministic. Needs numpy and scipy: `bash scripts/fit_hulls.sh` makes a venv with both and
fits every chapter 1 cobot.
"""

import argparse
import json
import math
import os
import sys
import xml.etree.ElementTree as ET

import numpy as np
from scipy.spatial import ConvexHull

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import check_capsules  # noqa: E402
import fit_capsules as fit  # noqa: E402


def link_meshes(urdf_path, root):
    """{link: [(mesh path, scale, origin or None)]} from a vendor URDF."""
    tree = ET.parse(urdf_path).getroot()
    out = {}
    for link in tree.findall("link"):
        for c in link.findall("collision"):
            mesh = c.find("geometry/mesh")
            if mesh is None:
                continue
            name = mesh.get("filename")
            if not name.startswith("package://"):
                sys.exit(f"{urdf_path}: link {link.get('name')}: mesh {name!r} is not a package:// path")
            rel = name[len("package://"):]
            found = [p for p in (os.path.join(root, rel),) if os.path.exists(p)]
            if not found:
                hits = [os.path.join(d, f) for d, _, fs in os.walk(root) for f in fs
                        if os.path.join(d, f).endswith(rel.split("/", 1)[1])]
                found = hits[:1]
            if not found:
                sys.exit(f"{urdf_path}: link {link.get('name')}: {rel} not found under {root}")
            scale = mesh.get("scale")
            scale = float(scale.split()[0]) if scale else (0.001 if name.lower().endswith(".dae") else 1.0)
            o = c.find("origin")
            origin = None
            if o is not None:
                xyz = [float(v) for v in o.get("xyz", "0 0 0").split()]
                rpy = [float(v) for v in o.get("rpy", "0 0 0").split()]
                origin = xyz + rpy
            out.setdefault(link.get("name"), []).append((found[0], scale, origin))
    return out


def point_triangle_distance(p, a, b, c):
    """Distance from each point of `p` (n x 3) to the triangle a, b, c (Ericson, Real-Time
    Collision Detection, 5.1.5), vectorized over the points."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = ap @ ab, ap @ ac
    bp = p - b
    d3, d4 = bp @ ab, bp @ ac
    cp = p - c
    d5, d6 = cp @ ab, cp @ ac
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    denom = va + vb + vc
    with np.errstate(divide="ignore", invalid="ignore"):
        v = vb / denom
        w = vc / denom
        closest = a + np.outer(v, ab) + np.outer(w, ac)
        # Vertex and edge regions, in Ericson's order (later ones override earlier).
        t_ab = np.clip(d1 / (d1 - d3), 0, 1)
        t_ac = np.clip(d2 / (d2 - d6), 0, 1)
        t_bc = np.clip((d4 - d3) / ((d4 - d3) + (d5 - d6)), 0, 1)
    regions = [
        ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), b + np.outer(t_bc, c - b)),
        ((vb <= 0) & (d2 >= 0) & (d6 <= 0), a + np.outer(t_ac, ac)),
        ((vc <= 0) & (d1 >= 0) & (d3 <= 0), a + np.outer(t_ab, ab)),
        ((d6 >= 0) & (d5 <= d6), np.broadcast_to(c, p.shape)),
        ((d3 >= 0) & (d4 <= d3), np.broadcast_to(b, p.shape)),
        ((d1 <= 0) & (d2 <= 0), np.broadcast_to(a, p.shape)),
    ]
    for mask, q in regions:
        closest = np.where(mask[:, None], q, closest)
    return np.linalg.norm(p - closest, axis=1)


def outside_distance(points, hull):
    """How far each point lies outside `hull` (0 inside): the distance to its nearest facet
    triangle for the points beyond some facet plane."""
    out = np.zeros(len(points))
    beyond = np.max(points @ hull.equations[:, :3].T + hull.equations[:, 3], axis=1) > 0
    if beyond.any():
        q = points[beyond]
        d = np.full(len(q), np.inf)
        for simplex in hull.simplices:
            a, b, c = hull.points[simplex]
            d = np.minimum(d, point_triangle_distance(q, a, b, c))
        out[beyond] = d
    return out


def simplify(points, max_points):
    """A subset of the hull's vertices, at most `max_points`, and the radius by which their
    hull, rounded, holds every point: starting from the extreme points along the axes, the
    point farthest beyond the current hull's facet planes is added until the budget is spent."""
    chosen = sorted({int(np.argmax(points[:, k] * sign)) for k in range(3) for sign in (1, -1)})
    while len(chosen) < max_points:
        hull = ConvexHull(points[chosen])
        beyond = np.max(points @ hull.equations[:, :3].T + hull.equations[:, 3], axis=1)
        k = int(np.argmax(beyond))
        if beyond[k] <= 1e-6:
            break
        chosen.append(k)
    chosen = sorted(chosen)
    radius = float(np.max(outside_distance(points, ConvexHull(points[chosen]))))
    return points[chosen], radius


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("robot")
    ap.add_argument("reference", help="the directory holding REFERENCE/ROBOT/ROBOT.urdf")
    ap.add_argument("--out", default=None)
    ap.add_argument("--max-points", type=int, default=96,
                    help="vertices kept per link; the rest are held by the rounding radius")
    args = ap.parse_args()
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    root = os.path.join(args.reference, args.robot)
    urdf = os.path.join(root, f"{args.robot}.urdf")
    ours = os.path.join(here, "robots", "urdf", f"{args.robot}.urdf")
    out_path = args.out or os.path.join(here, "robots", "hulls", f"{args.robot}.json")
    links = {}
    for link, meshes in sorted(link_meshes(urdf, root).items()):
        triangles = []
        for path, scale, origin in meshes:
            triangles.extend(fit.place(fit.read_mesh(path, scale), origin))
        points = np.array(fit.vertices(triangles))
        hull = ConvexHull(points)
        vertices = points[np.sort(hull.vertices)]
        kept, radius = simplify(vertices, args.max_points)
        # Outward rounding to 0.1 mm: each coordinate rounded away from the hull's centre;
        # the radius grows by the most a vertex moved (0.1 mm * sqrt(3)), so it still holds.
        centre = kept.mean(axis=0)
        rounded = [[math.floor(c * 1e4) / 1e4 if c < m else math.ceil(c * 1e4) / 1e4
                    for c, m in zip(p, centre)] for p in kept]
        radius = math.ceil((radius + 1e-4 * math.sqrt(3)) * 1e4) / 1e4
        try:
            caps = check_capsules.capsules(ours, link)
        except SystemExit:
            caps = None  # a link without environment capsules (none on these robots)
        outside = None
        if caps:
            outside = max(min(fit.distance_to_segment(tuple(p), a, b) - r for a, b, r in caps) for p in points)
            if outside > 0.05:
                sys.exit(f"{args.robot} {link}: the hull lies {outside:.3f} m outside our capsules: "
                         "the link frames differ from the vendor's")
        print(f"{args.robot} {link}: {len(points)} mesh vertices, {len(vertices)} on the hull, "
              f"{len(rounded)} kept, rounded by {radius * 1000:.1f} mm; "
              f"the mesh stands out of our capsules by "
              f"{'n/a' if outside is None else f'{outside * 1000:.1f} mm'}")
        links[link] = {"radius": radius, "points": rounded}
    doc = {
        "robot": args.robot,
        "derived_from": f"the vendor collision meshes named by {args.robot}/{args.robot}.urdf "
                        "(robots/reference; see its SOURCE.md), in the vendor link frames",
        "method": f"scripts/fit_hulls.py --max-points {args.max_points}: per link, at most that many "
                  "vertices of the meshes' convex hull (qhull; greedily, the farthest outside the "
                  "kept ones' hull next) and a radius: the kept vertices' hull, its surface grown by "
                  "the radius, holds the whole mesh",
        "units": "m",
        "links": links,
    }
    os.makedirs(os.path.dirname(out_path), exist_ok=True)
    # One link per line: the file stays diffable without a line per coordinate.
    head = {k: v for k, v in doc.items() if k != "links"}
    with open(out_path, "w") as f:
        f.write(json.dumps(head, indent=1)[:-2] + ',\n "links": {\n')
        f.write(",\n".join(f"  {json.dumps(k)}: {json.dumps(v, separators=(',', ':'))}" for k, v in links.items()))
        f.write("\n }\n}\n")
    print(f"wrote {out_path}")


if __name__ == "__main__":
    main()
