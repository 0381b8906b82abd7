#!/usr/bin/env python3
"""Check that a URDF link's capsules hold its vendor collision mesh.

    python3 scripts/check_capsules.py robots/urdf/ROBOT.urdf LINK MESH [MESH ...] [--scale 0.001]
        [--origin "x y z roll pitch yaw"]

Samples every triangle of the meshes (STL or Collada, read as scripts/fit_capsules.py reads them)
on a barycentric grid and prints how far the worst sample lies outside the union of the link's
environment capsules (the <collision> elements without a name; the H2515's `self_collision`
ones are Doosan's and are not bounds). A fit is conservative if that is below the planner's
safety margin (2 mm). Pure Python, deterministic.
"""

import argparse
import os
import re
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import fit_capsules as fit  # noqa: E402


def capsules(urdf, link):
    text = open(urdf).read()
    block = re.search(r'<link name="%s">(.*?)</link>' % re.escape(link), text, re.S)
    if block is None:
        sys.exit(f"{urdf}: no link `{link}`")
    out = []
    pattern = (
        r'<collision>\s*<origin xyz="([^"]+)" rpy="([^"]+)"/>\s*<geometry>\s*'
        r'<capsule radius="([^"]+)" length="([^"]+)"'
    )
    for m in re.finditer(pattern, block.group(1)):
        c = [float(v) for v in m.group(1).split()]
        rot = fit.rpy_matrix(*[float(v) for v in m.group(2).split()])
        r, length = float(m.group(3)), float(m.group(4))
        half = [rot[i][2] * length / 2 for i in range(3)]
        out.append((tuple(c[i] - half[i] for i in range(3)), tuple(c[i] + half[i] for i in range(3)), r))
    if not out:
        sys.exit(f"{urdf}: link `{link}` has no environment capsule")
    return out


def worst_outside(triangles, caps, n):
    worst, where = 0.0, None
    for t in triangles:
        for i in range(n + 1):
            for j in range(n + 1 - i):
                a, b = i / n, j / n
                p = tuple(a * t[0][k] + b * t[1][k] + (1 - a - b) * t[2][k] for k in range(3))
                d = min(fit.distance_to_segment(p, ca, cb) - r for ca, cb, r in caps)
                if d > worst:
                    worst, where = d, p
    return worst, where


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("urdf")
    ap.add_argument("link")
    ap.add_argument("mesh", nargs="+")
    ap.add_argument("--scale", type=float, default=None, help="mesh units to m [.dae: 0.001, else 1]")
    ap.add_argument("--steps", type=int, default=6, help="grid steps per triangle edge")
    ap.add_argument("--origin", type=fit.origin_arg, default=None,
                    help='the vendor <collision> origin "x y z roll pitch yaw" placing the mesh in the link frame')
    args = ap.parse_args()
    caps = capsules(args.urdf, args.link)
    triangles = []
    for m in args.mesh:
        scale = args.scale if args.scale is not None else (0.001 if m.lower().endswith(".dae") else 1.0)
        triangles.extend(fit.place(fit.read_mesh(m, scale), args.origin))
    worst, where = worst_outside(triangles, caps, args.steps)
    at = "" if where is None else f" at {tuple(round(x, 4) for x in where)}"
    print(f"{args.link}: {len(caps)} capsules, {len(triangles)} triangles; worst sample {worst * 1000:.1f} mm outside{at}")


if __name__ == "__main__":
    main()
