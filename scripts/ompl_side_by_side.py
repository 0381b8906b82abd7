#!/usr/bin/env python3
"""One planning query of the benchmark cell, planned side by side by palletwin's RRT-Connect
and by OMPL's RRTConnect (the `ompl` wheel from PyPI), on the same machine in one run.

The query comes from `plan/examples/ompl_query.rs` (the transport of the first box of the
benchmark cell whose transport is not one straight edge, box held, without the level
constraint). OMPL gets a simple validity checker in NumPy over the same geometry palletwin's
fast stage uses: the robot's spheres (forward kinematics from the same chain) against the
same boxes, and the same self pairs as sphere pairs, with the same margin. So both planners
answer "is this state free" for the same robot and scene; palletwin's answers are exact
(parry decides what its spheres cannot clear), OMPL's checker is the spheres alone (slightly
more conservative).

Edges: OMPL's discrete motion validator checks states at most 0.01 rad apart in the L2 norm of
joint space (its resolution set to 0.01 / the space's extent); palletwin cuts an edge so that
no joint moves more than 0.01 rad between states, and no point more than its sweep bound,
and skips the states a neighbour's clearance certifies. Both extend by at most 0.5 rad.

Run it with scripts/ompl_side_by_side.sh (builds the example, makes the venv).
"""

import argparse
import json
import statistics
import subprocess
import sys
import time

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou


def iso(d):
    m = np.eye(4)
    m[:3, :3] = np.array(d["r"])
    m[:3, 3] = np.array(d["t"])
    return m


def axis_rotation(axis, angle):
    """4x4 rotation by `angle` about the unit `axis` (Rodrigues)."""
    x, y, z = axis
    c, s = np.cos(angle), np.sin(angle)
    C = 1.0 - c
    return np.array([
        [c + x * x * C, x * y * C - z * s, x * z * C + y * s, 0.0],
        [y * x * C + z * s, c + y * y * C, y * z * C - x * s, 0.0],
        [z * x * C - y * s, z * y * C + x * s, c + z * z * C, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ])


# For the separating axes a_i x b_k: i, k and the indices that follow each (mod 3).
CROSS = tuple(
    np.array(v)
    for v in zip(*[(i, k, (i + 1) % 3, (i + 2) % 3, (k + 1) % 3, (k + 2) % 3) for i in range(3) for k in range(3)])
)


class SphereChecker:
    """The robot's spheres against boxes and against each other, in NumPy."""

    def __init__(self, model):
        self.base = iso(model["world_from_base"])
        self.origins = [iso(o) for o in model["joint_origins"]]
        self.axes = [np.array(a) / np.linalg.norm(a) for a in model["joint_axes"]]
        self.flange = iso(model["flange_offset"])
        self.margin = model["margin"]
        prims = model["prims"]
        # Every sphere: its frame, centre (homogeneous) and radius; and its primitive's range.
        frames, centres, radii, ranges = [], [], [], []
        for p in prims:
            start = len(radii)
            for x, y, z, r in p["spheres"]:
                frames.append(p["frame"])
                centres.append([x, y, z, 1.0])
                radii.append(r)
            ranges.append((start, len(radii)))
        self.frames = np.array(frames)
        self.centres = np.array(centres)
        self.radii = np.array(radii)
        # Cuboids (gripper parts, the held box) are tested against the boxes as boxes
        # (separating axes), the rest by their spheres: spheres that hold a box overshoot its
        # faces, and the deposit configuration puts the held box 1 cm over the deck.
        cuboids = model["cuboids"]
        env = [k for i in model["environment_prims"] if cuboids[i] is None for k in range(*ranges[i])]
        self.env = np.array(env, dtype=int)
        self.env_cuboids = [
            (p["frame"], iso(cuboids[i]["pose"]), np.array(cuboids[i]["half"]))
            for i, p in enumerate(prims)
            if cuboids[i] is not None and i in model["environment_prims"]
        ]
        boxes = model["boxes"]
        self.box_centre = np.array([b["pose"]["t"] for b in boxes])
        self.box_from_world = np.array([np.array(b["pose"]["r"]).T for b in boxes])
        self.box_half = np.array([b["half"] for b in boxes])
        self.box_bound = np.linalg.norm(self.box_half, axis=1)
        pi, pj = [], []
        for i, j in model["self_pairs"]:
            for a in range(*ranges[i]):
                for b in range(*ranges[j]):
                    pi.append(a)
                    pj.append(b)
        self.pi = np.array(pi, dtype=int)
        self.pj = np.array(pj, dtype=int)
        self.self_reach2 = (self.radii[self.pi] + self.radii[self.pj] + self.margin) ** 2
        self.env_reach2 = (self.radii[self.env] + self.margin) ** 2
        self.env_radii = self.radii[self.env] + self.margin
        self.calls = 0

    def world_frames(self, q):
        f = [self.base]
        for i in range(6):
            f.append(f[i] @ self.origins[i] @ axis_rotation(self.axes[i], q[i]))
        f.append(f[6] @ self.flange)
        return np.stack(f)

    def world_spheres(self, q, frames=None):
        frames = self.world_frames(q) if frames is None else frames
        # Each sphere's centre through its frame.
        return np.einsum("sij,sj->si", frames[self.frames], self.centres)[:, :3]

    def cuboid_hits(self, frames):
        """Whether a robot cuboid, grown by the margin, overlaps a box (separating axes)."""
        for frame, frame_from_box, half in self.env_cuboids:
            m = frames[frame] @ frame_from_box
            ra, ta, ha = m[:3, :3], m[:3, 3], half + self.margin
            # Broad phase: only the boxes whose bounding spheres meet this one's.
            near = np.linalg.norm(self.box_centre - ta, axis=1) <= np.linalg.norm(ha) + self.box_bound
            if not near.any():
                continue
            box_from_world = self.box_from_world[near]
            box_centre = self.box_centre[near]
            hb = self.box_half[near]
            # Each box's axes and centre in the robot box's frame.
            r = np.einsum("ji,bkj->bik", ra, box_from_world)
            t = (box_centre - ta) @ ra
            ar = np.abs(r) + 1e-9
            sep = np.any(np.abs(t) > ha + np.einsum("bik,bk->bi", ar, hb), axis=1)
            sep |= np.any(np.abs(np.einsum("bik,bi->bk", r, t)) > np.einsum("bik,i->bk", ar, ha) + hb, axis=1)
            # The nine axes a_i x b_k at once.
            i, k, i1, i2, k1, k2 = CROSS
            lhs = np.abs(t[:, i2] * r[:, i1, k] - t[:, i1] * r[:, i2, k])
            rhs = (ha[i1] * ar[:, i2, k] + ha[i2] * ar[:, i1, k]
                   + hb[:, k1] * ar[:, i, k2] + hb[:, k2] * ar[:, i, k1])
            sep |= np.any(lhs > rhs, axis=1)
            if not np.all(sep):
                return True
        return False

    def free(self, q):
        self.calls += 1
        frames = self.world_frames(q)
        if self.cuboid_hits(frames):
            return False
        c = self.world_spheres(q, frames)
        e = c[self.env]
        # Broad phase: the sphere and box pairs whose bounding spheres meet.
        gap = e[:, None, :] - self.box_centre[None]
        s, b = np.nonzero((gap * gap).sum(axis=2) <= (self.env_radii[:, None] + self.box_bound[None]) ** 2)
        if len(s):
            local = np.einsum("nij,nj->ni", self.box_from_world[b], gap[s, b])
            out = np.maximum(np.abs(local) - self.box_half[b], 0.0)
            if np.any((out * out).sum(axis=1) <= self.env_reach2[s]):
                return False
        d = c[self.pi] - c[self.pj]
        return not np.any((d * d).sum(axis=1) <= self.self_reach2)


def ompl_runs(query, runs, time_limit):
    checker = SphereChecker(query["model"])
    lo_hi = query["limits"]
    space = ob.RealVectorStateSpace(6)
    bounds = ob.RealVectorBounds(6)
    for i, (lo, hi) in enumerate(lo_hi):
        bounds.setLow(i, lo)
        bounds.setHigh(i, hi)
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    spent = [0.0]

    def valid(s):
        t = time.perf_counter()
        ok = checker.free([s[i] for i in range(6)])
        spent[0] += time.perf_counter() - t
        return ok

    si.setStateValidityChecker(valid)
    si.setStateValidityCheckingResolution(query["edge_resolution"] / space.getMaximumExtent())
    si.setup()
    start, goal = space.allocState(), space.allocState()
    for i in range(6):
        start[i] = query["start"][i]
        goal[i] = query["goal"][i]
    for name, q in (("start", query["start"]), ("goal", query["goal"])):
        if not checker.free(q):
            sys.exit(f"ompl_side_by_side: the query's {name} collides in the sphere checker")
    rows = []
    for seed in range(1, runs + 1):
        pdef = ob.ProblemDefinition(si)
        pdef.setStartAndGoalStates(start, goal)
        planner = og.RRTConnect(si)
        planner.setRange(query["max_step"])
        planner.setProblemDefinition(pdef)
        planner.setup()
        checker.calls = 0
        spent[0] = 0.0
        t = time.perf_counter()
        status = planner.solve(time_limit)
        seconds = time.perf_counter() - t
        search_calls = checker.calls
        solved = pdef.hasExactSolution()
        row = {"seed": seed, "solved": solved, "seconds": seconds, "checks": search_calls,
               "checker_seconds": spent[0]}
        if solved:
            path = pdef.getSolutionPath()
            row["raw_length_rad"] = path.length()
            simplifier = og.PathSimplifier(si)
            t = time.perf_counter()
            simplifier.reduceVertices(path, 25)
            row["shortcut_seconds"] = time.perf_counter() - t
            row["length_rad"] = path.length()
            row["shortcut_checks"] = checker.calls - search_calls
        else:
            row["status"] = str(status)
        rows.append(row)
    per_check = sum(r["checker_seconds"] for r in rows) / max(1, sum(r["checks"] for r in rows))
    return rows, per_check


def median(xs):
    return statistics.median(xs) if xs else float("nan")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--example", required=True, help="the built ompl_query example")
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--query", default="ompl_query.json", help="where the query is written")
    ap.add_argument("--time-limit", type=float, default=60.0, help="OMPL's limit per run (s)")
    ap.add_argument("--json", help="write every row here")
    a = ap.parse_args()
    if a.runs < 1:
        sys.exit("ompl_side_by_side: --runs must be at least 1")
    out = subprocess.run([a.example, a.query, str(a.runs)], capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"ompl_side_by_side: {a.example} failed:\n{out.stderr}")
    ours = [json.loads(line) for line in out.stdout.splitlines() if line.strip()]
    with open(a.query) as f:
        query = json.load(f)
    ou.setLogLevel(ou.LOG_WARN)
    ou.RNG.setSeed(1)
    theirs, per_check = ompl_runs(query, a.runs, a.time_limit)
    p_search = [r["search"]["seconds"] for r in ours if r["search"]["solved"]]
    p_total = [r["with_shortcuts"]["seconds"] for r in ours if r["with_shortcuts"]["solved"]]
    p_checks = [r["search"]["checks"] for r in ours if r["search"]["solved"]]
    o_search = [r["seconds"] for r in theirs if r["solved"]]
    o_total = [r["seconds"] + r["shortcut_seconds"] for r in theirs if r["solved"]]
    o_checks = [r["checks"] for r in theirs if r["solved"]]
    o_planner = [r["seconds"] - r["checker_seconds"] for r in theirs if r["solved"]]
    p_per_check = [r["search"]["seconds"] / r["search"]["checks"] for r in ours if r["search"]["solved"]]
    print(f"query: {query['cell']}, transport of {query['box']} ({query['side']} grasp, "
          f"{query['boxes_extracted_before']} boxes out before it), box held, no level constraint")
    print(f"geometry: {len(query['model']['prims'])} robot primitives, "
          f"{sum(len(p['spheres']) for p in query['model']['prims'])} spheres, "
          f"{len(query['model']['boxes'])} boxes, margin {query['model']['margin'] * 1e3:.0f} mm")
    print(f"{'':34} {'palletwin':>12} {'OMPL + NumPy':>14} {'ratio':>8}")
    rows = [
        ("solved", f"{len(p_search)}/{len(ours)}", f"{len(o_search)}/{len(theirs)}", ""),
        ("search median (ms)", f"{median(p_search) * 1e3:.2f}", f"{median(o_search) * 1e3:.1f}",
         f"{median(o_search) / median(p_search):.0f}x"),
        ("search + 25 shortcuts median (ms)", f"{median(p_total) * 1e3:.2f}",
         f"{median(o_total) * 1e3:.1f}", f"{median(o_total) / median(p_total):.0f}x"),
        ("states checked in the search, median", f"{median(p_checks):.0f}", f"{median(o_checks):.0f}", ""),
        ("search time per checked state (us)", f"{median(p_per_check) * 1e6:.1f}",
         f"{median([r['seconds'] / r['checks'] for r in theirs if r['solved']]) * 1e6:.0f}", ""),
        ("OMPL's search less its checker (ms)", "", f"{median(o_planner) * 1e3:.1f}",
         f"{median(o_planner) / median(p_search):.1f}x"),
    ]
    for name, p, o, r in rows:
        print(f"{name:34} {p:>12} {o:>14} {r:>8}")
    print(f"OMPL's NumPy validity checker: {per_check * 1e6:.0f} us per state, timed inside the searches")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"palletwin": ours, "ompl": theirs, "ompl_check_seconds": per_check}, f, indent=1)


if __name__ == "__main__":
    main()
