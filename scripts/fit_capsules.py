#!/usr/bin/env python3
"""Fit enclosing capsules to a link's collision mesh, for the URDFs in robots/urdf.

    python3 scripts/fit_capsules.py MESH.stl [--scale 0.001] [--pieces 2]

Reads a binary or ASCII STL (vertices in the link frame, as the vendors' URDFs place their
collision meshes with an identity origin) and prints URDF <collision> elements whose capsules
together contain every vertex: one capsule, or the mesh cut in two by a plane normal to a link
axis, a capsule per piece, the cut chosen to minimise the summed capsule volume. kinematics.md
§7 gives one enclosing capsule per link; a long link with an offset housing (the HC20DT
forearm and wrist) is far tighter as two.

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
    data = open(path, "rb").read()
    points = set()
    if data[:5] == b"solid" and b"facet" in data[:512]:
        for line in data.decode("ascii", "replace").splitlines():
            parts = line.split()
            if parts and parts[0] == "vertex":
                points.add(tuple(float(v) * scale for v in parts[1:4]))
    else:
        (n,) = struct.unpack_from("<I", data, 80)
        for k in range(n):
            off = 84 + 50 * k + 12
            for v in range(3):
                x, y, z = struct.unpack_from("<fff", data, off + 12 * v)
                points.add((x * scale, y * scale, z * scale))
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


def best_split(points):
    best = None
    for k in range(3):
        values = sorted(p[k] for p in points)
        for frac in [i / 20 for i in range(2, 19)]:
            cut = values[int(frac * (len(values) - 1))]
            lo = [p for p in points if p[k] <= cut]
            hi = [p for p in points if p[k] >= cut]
            if len(lo) < 4 or len(hi) < 4:
                continue
            pieces = [best_capsule(lo), best_capsule(hi)]
            total = sum(volume(c) for c in pieces)
            if best is None or total < best[0]:
                best = (total, pieces, "xyz"[k], cut)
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
    ap.add_argument("mesh")
    ap.add_argument("--scale", type=float, default=1.0, help="mesh units to m (0.001 for mm)")
    ap.add_argument("--pieces", type=int, choices=[1, 2], default=2)
    args = ap.parse_args()
    points = read_stl(args.mesh, args.scale)
    if len(points) < 4:
        sys.exit(f"{args.mesh}: fewer than 4 vertices; is it an STL file?")
    one = best_capsule(points)
    print(f"<!-- {args.mesh}: {len(points)} vertices; one capsule {volume(one) * 1e3:.2f} L -->")
    if args.pieces == 1:
        print(urdf(one))
        return
    total, pieces, axis, cut = best_split(points)
    print(f"<!-- two capsules, cut at {axis} = {cut:.3f} m: {total * 1e3:.2f} L -->")
    if total >= volume(one):
        print("<!-- two are no tighter than one: -->")
        print(urdf(one))
        return
    for c in pieces:
        a, b, r = c
        print(f"<!-- a {tuple(round(x, 3) for x in a)} b {tuple(round(x, 3) for x in b)} r {r:.3f} -->")
        print(urdf(c))


if __name__ == "__main__":
    main()
