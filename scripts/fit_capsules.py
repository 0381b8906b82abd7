#!/usr/bin/env python3
"""Fit enclosing capsules to a link's collision mesh, for the URDFs in robots/urdf.

    python3 scripts/fit_capsules.py MESH.stl|MESH.dae [MESH ...] [--scale 0.001] [--pieces 1|2|3] [--each]
        [--origin "x y z roll pitch yaw"]

Reads binary or ASCII STL or Collada (.dae: each geometry's triangles, moved by the matrix of
the scene node that instances it), in the link frame: as the HC20DT's and H2515's URDFs place their
collision meshes (identity origin), or moved there by --origin, the vendor URDF's
<collision><origin> (UR's). Several files are one link's meshes, fitted together,
or with --each one capsule per file (the H2515's links come as 2-3 separate housings). Prints
URDF <collision> elements whose capsules together hold the whole mesh surface: one capsule, or
the mesh cut into 2-3 slabs by planes normal to one link axis, a capsule per slab (each holds
its slab's corners and the points where faces cross the planes), the cuts chosen to minimise
the summed capsule volume. kinematics.md §7 gives one enclosing capsule per link.

Minimum volume is not minimum reach: a capsule's round ends stand out past a flat face of the
mesh by up to its radius, and a tilted capsule can stand out where the single one did not.
Check a fit against the link's neighbours before using it: the two-capsule fit of the HC20DT's
link_2_l reached 8 cm below its shoulder housing, into the mobile base, and was not used.

Pure Python (no numpy on the build machines). Deterministic.
"""

import argparse
import math
import random
import struct
import sys


def read_stl(path, scale):
    """Triangles of a binary or ASCII STL, each a tuple of three points."""
    data = open(path, "rb").read()
    triangles = []
    if data[:5] == b"solid" and b"facet" in data[:512]:
        corners = []
        for line in data.decode("ascii", "replace").splitlines():
            parts = line.split()
            if parts and parts[0] == "vertex":
                corners.append(tuple(float(v) * scale for v in parts[1:4]))
                if len(corners) == 3:
                    triangles.append(tuple(corners))
                    corners = []
    else:
        (n,) = struct.unpack_from("<I", data, 80)
        for k in range(n):
            off = 84 + 50 * k + 12
            triangles.append(
                tuple(tuple(c * scale for c in struct.unpack_from("<fff", data, off + 12 * v)) for v in range(3))
            )
    return triangles


def read_dae(path, scale):
    """Triangles of a Collada file: each geometry's, moved by the matrix of the node instancing it."""
    import xml.etree.ElementTree as ET

    root = ET.parse(path).getroot()
    ns = root.tag.split("}")[0] + "}" if root.tag.startswith("{") else ""
    matrices = {}
    for node in root.iter(ns + "node"):
        inst = node.find(ns + "instance_geometry")
        if inst is None:
            continue
        m = node.find(ns + "matrix")
        values = [float(v) for v in m.text.split()] if m is not None else []
        if len(values) != 16:
            values = [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]
        matrices[inst.get("url").lstrip("#")] = values
    triangles = []
    for geometry in root.iter(ns + "geometry"):
        m = matrices.get(geometry.get("id"))
        if m is None:
            continue  # not in the scene
        mesh = geometry.find(ns + "mesh")
        vertices = mesh.find(ns + "vertices")
        source_id = next(
            i.get("source").lstrip("#") for i in vertices.findall(ns + "input") if i.get("semantic") == "POSITION"
        )
        source = next(s for s in mesh.findall(ns + "source") if s.get("id") == source_id)
        values = [float(v) for v in source.find(ns + "float_array").text.split()]
        points = []
        for k in range(0, len(values) - 2, 3):
            x, y, z = values[k : k + 3]
            p = [m[4 * r] * x + m[4 * r + 1] * y + m[4 * r + 2] * z + m[4 * r + 3] for r in range(3)]
            points.append(tuple(c * scale for c in p))
        for prim in mesh.findall(ns + "triangles"):
            inputs = prim.findall(ns + "input")
            stride = 1 + max(int(i.get("offset")) for i in inputs)
            vertex_offset = next(int(i.get("offset")) for i in inputs if i.get("semantic") == "VERTEX")
            index = [int(v) for v in prim.find(ns + "p").text.split()]
            corners = [points[index[k + vertex_offset]] for k in range(0, len(index), stride)]
            triangles.extend(tuple(corners[k : k + 3]) for k in range(0, len(corners) - 2, 3))
        if mesh.find(ns + "polylist") is not None or mesh.find(ns + "polygons") is not None:
            sys.exit(f"{path}: polylist/polygons primitives are not read; triangulate the mesh")
    return triangles


def read_mesh(path, scale):
    return read_dae(path, scale) if path.lower().endswith(".dae") else read_stl(path, scale)


def rpy_matrix(r, p, y):
    """URDF roll-pitch-yaw (fixed axes x, y, z) as a rotation matrix."""
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]


def place(triangles, origin):
    """Triangles moved into the link frame by a vendor <collision> origin "x y z roll pitch yaw"
    (UR's URDFs place their meshes with one; None: the mesh is in the link frame already)."""
    if origin is None:
        return triangles
    x, y, z, r, p, w = origin
    m = rpy_matrix(r, p, w)
    t = (x, y, z)

    def move(q):
        return tuple(sum(m[i][k] * q[k] for k in range(3)) + t[i] for i in range(3))

    return [tuple(move(q) for q in tri) for tri in triangles]


def origin_arg(text):
    """--origin "x y z roll pitch yaw" (m, rad), as in a URDF <collision><origin>."""
    values = [float(v) for v in text.replace(",", " ").split()]
    if len(values) != 6:
        raise argparse.ArgumentTypeError(f"--origin {text!r}: six numbers x y z roll pitch yaw")
    return values


def vertices(triangles):
    return sorted(set(p for t in triangles for p in t))


def slab(triangles, k, lo, hi):
    """The points of each triangle's part between the planes p[k] = lo and p[k] = hi (None: no
    bound): the corners inside and where its edges cross a plane. A capsule holding them holds
    the part (their convex hull), so pieces cut at the planes hold every face that crosses one.
    (Cutting the vertex set alone does not: a long face crossing a cut lies in neither piece's
    hull, and the first two-capsule HC20DT forearm left mesh 7 cm outside.)"""
    points = set()
    for t in triangles:
        poly = list(t)
        for cut, below in ((lo, False), (hi, True)):
            if cut is None:
                continue
            out = []
            for j in range(len(poly)):
                p, q = poly[j], poly[(j + 1) % len(poly)]
                p_in = p[k] <= cut if below else p[k] >= cut
                q_in = q[k] <= cut if below else q[k] >= cut
                if p_in:
                    out.append(p)
                if p_in != q_in:
                    f = (cut - p[k]) / (q[k] - p[k])
                    out.append(tuple(p[m] + f * (q[m] - p[m]) for m in range(3)))
            poly = out
            if not poly:
                break
        points.update(poly)
    return sorted(points)


def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def norm(a):
    return math.sqrt(dot(a, a))


def basis(axis):
    """Two unit vectors normal to `axis` and to each other."""
    helper = (1.0, 0.0, 0.0) if abs(axis[0]) < 0.9 else (0.0, 1.0, 0.0)
    u = sub(helper, tuple(axis[i] * dot(helper, axis) for i in range(3)))
    u = tuple(c / norm(u) for c in u)
    v = (
        axis[1] * u[2] - axis[2] * u[1],
        axis[2] * u[0] - axis[0] * u[2],
        axis[0] * u[1] - axis[1] * u[0],
    )
    return u, v


def circle2(a, b):
    c = ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2)
    return c, math.dist(a, c)


def circle3(a, b, c):
    d = 2 * (a[0] * (b[1] - c[1]) + b[0] * (c[1] - a[1]) + c[0] * (a[1] - b[1]))
    if abs(d) < 1e-15:
        # Collinear: the circle over the two farthest apart.
        pairs = [(a, b), (a, c), (b, c)]
        return max((circle2(p, q) for p, q in pairs), key=lambda cr: cr[1])
    sa, sb, sc = dot2(a), dot2(b), dot2(c)
    ux = (sa * (b[1] - c[1]) + sb * (c[1] - a[1]) + sc * (a[1] - b[1])) / d
    uy = (sa * (c[0] - b[0]) + sb * (a[0] - c[0]) + sc * (b[0] - a[0])) / d
    return (ux, uy), math.dist(a, (ux, uy))


def dot2(p):
    return p[0] * p[0] + p[1] * p[1]


def inside(circle, p):
    return math.dist(circle[0], p) <= circle[1] * (1 + 1e-12) + 1e-12


def enclosing_circle(points):
    """Welzl's smallest enclosing circle (iterative, seeded shuffle)."""
    pts = list(points)
    random.Random(1).shuffle(pts)
    c = (pts[0], 0.0)
    for i, p in enumerate(pts):
        if inside(c, p):
            continue
        c = (p, 0.0)
        for j in range(i):
            q = pts[j]
            if inside(c, q):
                continue
            c = circle2(p, q)
            for k in range(j):
                if not inside(c, pts[k]):
                    c = circle3(p, q, pts[k])
    return c


def fit(points, axis):
    """The smallest capsule along `axis` holding `points`: (end a, end b, radius)."""
    u, v = basis(axis)
    (cu, cv), r = enclosing_circle([(dot(p, u), dot(p, v)) for p in points])
    t = [dot(p, axis) for p in points]
    rho2 = [(dot(p, u) - cu) ** 2 + (dot(p, v) - cv) ** 2 for p in points]
    s = [math.sqrt(max(r * r - q, 0.0)) for q in rho2]
    t0 = min(ti + si for ti, si in zip(t, s))
    t1 = max(ti - si for ti, si in zip(t, s))
    if t0 > t1:
        t0 = t1 = (t0 + t1) / 2
    centre = tuple(cu * u[i] + cv * v[i] for i in range(3))
    a = tuple(centre[i] + t0 * axis[i] for i in range(3))
    b = tuple(centre[i] + t1 * axis[i] for i in range(3))
    # The collapsed case may leave points outside: grow the radius to hold them all.
    r = max(r, max(distance_to_segment(p, a, b) for p in points))
    return a, b, r


def distance_to_segment(p, a, b):
    ab = sub(b, a)
    length2 = dot(ab, ab)
    t = 0.0 if length2 == 0 else max(0.0, min(1.0, dot(sub(p, a), ab) / length2))
    return norm(sub(p, tuple(a[i] + t * ab[i] for i in range(3))))


def volume(c):
    a, b, r = c
    return math.pi * r * r * norm(sub(b, a)) + 4.0 / 3.0 * math.pi * r**3


def principal_axis(points):
    n = len(points)
    m = [sum(p[i] for p in points) / n for i in range(3)]
    cov = [[sum((p[i] - m[i]) * (p[j] - m[j]) for p in points) / n for j in range(3)] for i in range(3)]
    x = (1.0, 0.7, 0.3)
    for _ in range(100):
        y = tuple(sum(cov[i][j] * x[j] for j in range(3)) for i in range(3))
        ny = norm(y)
        if ny == 0:
            return (1.0, 0.0, 0.0)
        x = tuple(c / ny for c in y)
    return x


def best_capsule(points):
    axes = [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), principal_axis(points)]
    return min((fit(points, ax) for ax in axes), key=volume)


def best_split(triangles, pieces):
    """Cut the mesh into `pieces` slabs along one link axis, the planes on a 24-step grid over
    the mesh's extent, a capsule per slab: the cut with the least summed volume."""
    import itertools

    points = vertices(triangles)
    best = None
    for k in range(3):
        lo, hi = min(p[k] for p in points), max(p[k] for p in points)
        grid = [lo + (hi - lo) * i / 24 for i in range(1, 24)]
        for cuts in itertools.combinations(grid, pieces - 1):
            bounds = [None, *cuts, None]
            slabs = [slab(triangles, k, bounds[i], bounds[i + 1]) for i in range(pieces)]
            if any(len(s) < 2 for s in slabs):
                continue
            capsules = [best_capsule(s) for s in slabs]
            total = sum(volume(c) for c in capsules)
            if best is None or total < best[0]:
                best = (total, capsules, "xyz"[k], list(cuts))
    return best


def urdf(c, name=None):
    a, b, r = c
    d = sub(b, a)
    length = norm(d)
    centre = tuple((a[i] + b[i]) / 2 for i in range(3))
    if length < 1e-9:
        pitch = yaw = 0.0
    else:
        pitch = math.acos(max(-1.0, min(1.0, d[2] / length)))
        yaw = math.atan2(d[1], d[0])
    # Round outwards so the printed capsule still holds every vertex.
    r = math.ceil(r * 1000) / 1000
    length = math.ceil(length * 10000) / 10000
    attr = f' name="{name}"' if name else ""
    return (
        f"    <collision{attr}>\n"
        f'      <origin xyz="{centre[0]:.4f} {centre[1]:.4f} {centre[2]:.4f}" rpy="0 {pitch:.4f} {yaw:.4f}"/>\n'
        f"      <geometry>\n"
        f'        <capsule radius="{r:.3f}" length="{length:.4f}"/>\n'
        f"      </geometry>\n"
        f"    </collision>"
    )


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mesh", nargs="+")
    ap.add_argument("--scale", type=float, default=1.0, help="mesh units to m (0.001 for mm)")
    ap.add_argument("--pieces", type=int, choices=[1, 2, 3], default=2)
    ap.add_argument("--each", action="store_true", help="one capsule per mesh file")
    ap.add_argument("--origin", type=origin_arg, default=None,
                    help='the vendor <collision> origin "x y z roll pitch yaw" placing the mesh in the link frame')
    args = ap.parse_args()
    meshes = {}
    for path in args.mesh:
        meshes[path] = place(read_mesh(path, args.scale), args.origin)
        if len(vertices(meshes[path])) < 4:
            sys.exit(f"{path}: fewer than 4 vertices; is it an STL or Collada mesh?")
    if args.each:
        total = 0.0
        for path, triangles in meshes.items():
            points = vertices(triangles)
            c = best_capsule(points)
            total += volume(c)
            print(f"<!-- {path}: {len(points)} vertices; {volume(c) * 1e3:.2f} L, r {c[2]:.3f} -->")
            print(urdf(c))
        print(f"<!-- {len(meshes)} capsules: {total * 1e3:.2f} L -->")
        return
    triangles = [t for ts in meshes.values() for t in ts]
    points = vertices(triangles)
    one = best_capsule(points)
    print(f"<!-- {' '.join(args.mesh)}: {len(points)} vertices; one capsule {volume(one) * 1e3:.2f} L -->")
    if args.pieces == 1:
        print(urdf(one))
        return
    total, pieces, axis, cuts = best_split(triangles, args.pieces)
    at = ", ".join(f"{c:.3f}" for c in cuts)
    print(f"<!-- {args.pieces} capsules, cut at {axis} = {at} m: {total * 1e3:.2f} L -->")
    if total >= volume(one):
        print(f"<!-- {args.pieces} are no tighter than one: -->")
        print(urdf(one))
        return
    for c in pieces:
        a, b, r = c
        print(f"<!-- a {tuple(round(x, 3) for x in a)} b {tuple(round(x, 3) for x in b)} r {r:.3f} -->")
        print(urdf(c))


if __name__ == "__main__":
    main()
