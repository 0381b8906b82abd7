#!/usr/bin/env python3
"""Write scenarios/tamp/*.toml: the six manipulation tasks of thesis §2.3.2, reconstructed.

The thesis publishes no dimensions. Every number is chosen here so that each task satisfies
what its text claims (scenarios/tamp/README.md lists them and the claims). Shared layout: a
UR10 on a 0.8 m pedestal at the world origin looking along +x, tables 0.75 m high, boxes
0.08 x 0.08 x 0.12 m standing PLACE_CLEARANCE (4 mm) above their support. A front grasp needs
its box face within 0.12 m of the support's front edge (the 0.11 m gripper; the wrist hangs
below the tool line past that), so boxes grasped from the front stand near an edge.

Usage: python3 scripts/tamp_scenarios.py  (from the repository root)
"""

import math
import os

TOP = 0.75
CLEAR = 0.004
BOX = (0.08, 0.08, 0.12)
# Box counts of the scalability study (thesis Fig. 2.14: 1-8; 12 for the target).
SCALING = [1, 2, 3, 4, 5, 6, 7, 8, 10, 12]
OUT = os.path.join(os.path.dirname(__file__), "..", "scenarios", "tamp")

HEAD = """[robot]
model = "ur10"
base = { xyz = [0.0, 0.0, 0.8] }
# Tool down between the tables, elbow up.
home = [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]
"""


def r(v):
    return round(v, 4)


def obstacle(name, lo, hi):
    c = [r((a + b) / 2) for a, b in zip(lo, hi)]
    s = [r(b - a) for a, b in zip(lo, hi)]
    return f'\n[[obstacle]]\nname = "{name}"\ncenter = {c}\nsize = {s}\n'


def region(name, c, s):
    return f'\n[[region]]\nname = "{name}"\ncenter = {[r(x) for x in c]}\nsize = {[r(x) for x in s]}\n'


def obj(name, color, size, grasps, regions, xy, support=TOP):
    z = r(support + size[2] / 2 + CLEAR)
    g = ", ".join(f'"{x}"' for x in grasps)
    rg = ", ".join(f'"{x}"' for x in regions)
    return (
        f'\n[[object]]\nname = "{name}"\ncolor = "{color}"\nsize = {list(size)}\n'
        f"grasps = [{g}]\nregions = [{rg}]\nstart = {{ xyz = [{r(xy[0])}, {r(xy[1])}, {z}] }}\n"
    )


def pose(name, reg, xy):
    return f'\n[[pose]]\nname = "{name}"\nregion = "{reg}"\nxy = [{r(xy[0])}, {r(xy[1])}]\n'


def goal(o, reg, p):
    return f'\n[[goal]]\nobject = "{o}"\nregion = "{reg}"\npose = "{p}"\n'


def table(name, x0, x1, y0, y1, top=TOP):
    return obstacle(name, (x0, y0, 0.0), (x1, y1, top))


def walls(prefix, cx, cy, half, height, t=0.02):
    """Four 2 cm walls around a square of side 2 * half, from the table top up."""
    z0, z1 = TOP, TOP + height
    return (
        obstacle(f"{prefix}_front", (cx - half - t, cy - half - t, z0), (cx - half, cy + half + t, z1))
        + obstacle(f"{prefix}_back", (cx + half, cy - half - t, z0), (cx + half + t, cy + half + t, z1))
        + obstacle(f"{prefix}_left", (cx - half, cy + half, z0), (cx + half, cy + half + t, z1))
        + obstacle(f"{prefix}_right", (cx - half, cy - half - t, z0), (cx + half, cy - half, z1))
    )


PEDESTAL = obstacle("pedestal", (-0.08, -0.08, 0.0), (0.08, 0.08, 0.78))


def header(name, desc, comment):
    return f"# Thesis §2.3.2, {comment}\n# Written by scripts/tamp_scenarios.py; dimensions and why: scenarios/tamp/README.md.\nname = \"{name}\"\ndescription = \"{desc}\"\n\n" + HEAD + PEDESTAL


def transfer(name, desc, comment, extra, n=3, side=0.4, pick_table=(0.45, 0.95, -0.7, -0.2)):
    """Transfer 1-3; `n` boxes, the place table side `side` (Fig. 2.14 scales it)."""
    s = header(name, desc, comment)
    s += table("picktable", *pick_table)
    half = max(side / 2 + 0.05, 0.25)
    s += table("placetable_body", 0.7 - half, 0.7 + half, 0.45 - half, 0.45 + half)
    s += region("placetable", (0.7, 0.45, TOP), (side, side))
    s += extra
    # Start and goal grids: 0.12 m apart (the 0.1 m gripper between 0.08 m boxes).
    cols = math.ceil(math.sqrt(n))
    for i in range(n):
        x = 0.6 + 0.12 * (i % 3)
        y = -0.55 + 0.12 * (i // 3) + (0.06 if i % 3 == 1 else 0.0)
        s += obj(f"O{i + 1}", "red", BOX, ["top"], ["placetable"], (x, y))
    step = min(0.12, (side - BOX[0]) / max(cols - 1, 1)) if cols > 1 else 0.0
    for i in range(n):
        gx = 0.7 - step * (cols - 1) / 2 + step * (i % cols)
        gy = 0.45 - step * (cols - 1) / 2 + step * (i // cols)
        s += pose(f"g{i + 1}", "placetable", (gx, gy))
    for i in range(n):
        s += goal(f"O{i + 1}", "placetable", f"g{i + 1}")
    return s


def pick_walls(n, height):
    """Walls around the start grid of `n` boxes (3 per row, rows 0.12 m apart), and a pick
    table under them; for n <= 3 exactly Transfer 2's."""
    rows = math.ceil(n / 3)
    cy = -0.49 + 0.06 * (rows - 1)
    y_lo, y_hi = -0.59, -0.55 + 0.12 * (rows - 1) + 0.06 + 0.04
    half = max(0.2, (y_hi - y_lo) / 2 + 0.1)
    table_xy = (
        min(0.45, 0.72 - half - 0.01),
        max(0.95, 0.72 + half + 0.01),
        min(-0.7, cy - half - 0.01),
        max(-0.2, cy + half + 0.01),
    )
    return walls("pickwall", 0.72, r(cy), r(half), height), tuple(r(v) for v in table_xy)


def transfer2_scaled(n):
    """Fig. 2.14: Transfer 2 with n boxes, the place table side 0.4 sqrt(n / 3) m."""
    side = r(0.4 * math.sqrt(n / 3))
    extra, pick_table = pick_walls(n, 0.15)
    return transfer(
        f"transfer2_n{n}",
        f"Transfer 2 with {n} boxes inside 0.15 m walls; the place table side 0.4 sqrt(n/3) = {side} m",
        f"Transfer 2 scaled to {n} boxes (Fig. 2.14): the place region side 0.4 sqrt(n/3) m, the\n# walls and the pick table grown to hold the start grid.",
        extra,
        n=n,
        side=side,
        pick_table=pick_table,
    )


def extraction():
    s = header(
        "extraction",
        "Move red O1, O2 to the place table; blue O3, O4 in front of them must be moved first (top or front grasps)",
        "Extraction: red O1, O2 stand behind blue O3, O4 under a low roof: no room above the\n# red ones for a top grasp, and the blue ones block their front grasp.",
    )
    s += table("picktable_body", 0.64, 0.98, -0.9, -0.2)
    roof = TOP + BOX[2] + 0.06
    # Over the red boxes only (3 cm ahead of their faces): a red box backed out along its
    # 12 cm approach is clear of it.
    s += obstacle("roof", (0.73, -0.62, roof), (0.94, -0.28, roof + 0.02))
    s += obstacle("roof_post_left", (0.92, -0.3, TOP), (0.94, -0.28, roof))
    s += obstacle("roof_post_right", (0.92, -0.62, TOP), (0.94, -0.6, roof))
    s += table("placetable_body", 0.58, 0.95, 0.2, 0.7)
    s += region("placetable", (0.76, 0.45, TOP), (0.36, 0.5))
    s += region("picktable", (0.7, -0.79, TOP), (0.12, 0.2))
    s += obj("O1", "red", BOX, ["top", "front"], ["placetable"], (0.8, -0.52))
    s += obj("O2", "red", BOX, ["top", "front"], ["placetable"], (0.8, -0.38))
    s += obj("O3", "blue", BOX, ["top", "front"], ["picktable"], (0.68, -0.52))
    s += obj("O4", "blue", BOX, ["top", "front"], ["picktable"], (0.68, -0.38))
    s += pose("g1", "placetable", (0.63, 0.36)) + pose("g2", "placetable", (0.63, 0.54))
    s += pose("b1", "picktable", (0.68, -0.85)) + pose("b2", "picktable", (0.68, -0.73))
    s += goal("O1", "placetable", "g1") + goal("O2", "placetable", "g2")
    return s


def regrasping():
    s = header(
        "regrasping",
        "Move O from the tray to the shelf; it must be regrasped on the table",
        "Regrasping: the red box starts in a tight tray (top grasp only) and must end on a shelf\n# under a low roof (front grasp only): it is put down on the table and grasped again.",
    )
    s += table("picktable", 0.58, 0.98, -0.75, -0.25)
    tx, ty, g, t, h = 0.85, -0.6, 0.01, 0.02, 0.10
    half = BOX[0] / 2 + g
    s += walls("tray", tx, ty, half, h, t)
    s += region("table", (0.64, -0.35, TOP), (0.12, 0.16))
    s += table("shelf_body", 0.6, 0.95, 0.2, 0.7)
    roof = TOP + BOX[2] + 0.05
    s += obstacle("shelf_roof", (0.6, 0.2, roof), (0.95, 0.7, roof + 0.02))
    s += obstacle("shelf_back", (0.93, 0.2, TOP), (0.95, 0.7, roof))
    s += region("shelf", (0.68, 0.45, TOP), (0.16, 0.3))
    s += obj("O", "red", BOX, ["top", "front"], ["table", "shelf"], (tx, ty))
    s += pose("t1", "table", (0.64, -0.35)) + pose("s1", "shelf", (0.66, 0.45))
    s += goal("O", "shelf", "s1")
    return s


def culprit():
    s = header(
        "culprit",
        "Take O1 out of the chest to the table; the panel O2 on the chest's opening must go to the floor first",
        "Culprit: red O1 (0.16 x 0.16 x 0.12 m) stands in a closed chest under a 0.30 m square\n# opening in its lid; blue panel O2 lies on the lid and leaves 0.14 m of the opening free: the\n# gripper (0.10 m) reaches O1 through it and can lift and slide it inside, but O1 does not fit\n# through. With the panel on the floor, O1 comes out.",
    )
    s += table("chest_table", 0.56, 0.98, -0.72, -0.18)
    x0, x1, y0, y1, t = 0.6, 0.96, -0.63, -0.27, 0.02  # outer walls
    red = (0.16, 0.16, 0.12)
    lid = TOP + CLEAR + red[2] + 0.06  # 6 cm to lift O1 inside
    s += walls("chest", (x0 + x1) / 2, (y0 + y1) / 2, (x1 - x0) / 2 - t, lid - TOP, t)
    # The lid around a 0.30 x 0.30 m opening at x 0.63-0.93, y -0.60 - -0.30.
    hx0, hx1, hy0, hy1 = 0.63, 0.93, -0.60, -0.30
    s += obstacle("lid_front", (x0, y0, lid), (hx0, y1, lid + t))
    s += obstacle("lid_back", (hx1, y0, lid), (x1, y1, lid + t))
    s += obstacle("lid_left", (hx0, hy1, lid), (hx1, y1, lid + t))
    s += obstacle("lid_right", (hx0, y0, lid), (hx1, hy0, lid + t))
    s += table("table_body", 0.45, 0.95, 0.2, 0.7)
    s += region("table", (0.7, 0.45, TOP), (0.4, 0.4))
    s += region("floor", (-0.5, 0.0, 0.0), (0.4, 0.5))  # behind the robot, within reach
    # O1 under the free part of the opening (x 0.79-0.93).
    s += obj("O1", "red", red, ["top"], ["table"], (0.85, -0.45))
    panel = (0.18, 0.36, 0.02)  # x 0.61-0.79: 0.14 m of the opening left free
    s += obj("O2", "blue", panel, ["top"], ["floor"], (0.61 + panel[0] / 2, -0.45), support=lid + t)
    s += pose("t1", "table", (0.7, 0.45)) + pose("f1", "floor", (-0.5, 0.0))
    s += goal("O1", "table", "t1")
    return s


def main():
    files = {
        "transfer1": transfer(
            "transfer1",
            "Move O1, O2, O3 from the pick table to the place table (top grasps, no obstacles)",
            "Transfer 1: three red boxes go from the pick table to the place table; nothing\n# stands between them. Grasps from above only.",
            "",
        ),
        "transfer2": transfer(
            "transfer2",
            "Transfer 2: the three red boxes stand inside 0.15 m walls on the pick table; top grasps only",
            "Transfer 2: as Transfer 1 with 0.15 m walls around the boxes.",
            walls("pickwall", 0.72, -0.49, 0.2, 0.15),
        ),
        "transfer3": transfer(
            "transfer3",
            "Transfer 3: walls around the boxes (0.2 m) and around the place region (0.15 m); top grasps only",
            "Transfer 3: as Transfer 2 with higher walls and walls around the place region too.",
            walls("pickwall", 0.72, -0.49, 0.2, 0.2) + walls("placewall", 0.7, 0.45, 0.22, 0.15),
        ),
        "extraction": extraction(),
        "regrasping": regrasping(),
        "culprit": culprit(),
    }
    for name, text in files.items():
        with open(os.path.join(OUT, f"{name}.toml"), "w") as f:
            f.write(text)
    os.makedirs(os.path.join(OUT, "scaling"), exist_ok=True)
    for n in SCALING:
        with open(os.path.join(OUT, "scaling", f"transfer2_n{n}.toml"), "w") as f:
            f.write(transfer2_scaled(n))


if __name__ == "__main__":
    main()
