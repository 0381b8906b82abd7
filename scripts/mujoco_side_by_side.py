#!/usr/bin/env python3
"""The 168-box high rack in palletwin and in MuJoCo, side by side on one core (issue 21).

`palletwin bench settle --scene-out scene.json` runs the scene in the twin and writes what it
simulated: every fixed solid, every box (size, mass, inertia, pose), the friction, the timestep
and the schedule (stand, take the top layer's front row away box by box, stand). This script
builds the same scene as an MJCF model, runs the same schedule in MuJoCo (PyPI `mujoco`), once
with MuJoCo's default settings and once with its sleeping islands on, and prints one table:
real-time factor per phase, how deep the stack settled, how deep the contacts went, how far the
kept boxes moved while the row was taken away.

What differs, and is stated in the table's notes: MuJoCo's boxes have sharp edges (the twin's
are rounded by `box_edge_radius_m`); MuJoCo's contacts are soft by its own defaults (solref
0.02 s, solimp 0.9-0.95), restitution is not modelled there. A box taken away has its contacts
switched off and is moved 100 m away in MuJoCo; in the twin it is fixed in place with its
collider off.

Usage (CPU 1, release build):
    bash scripts/mujoco_side_by_side.sh [--core 1] [--out DIR]
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np


def mjcf(scene: dict, sleep: bool) -> str:
    """The scene as MJCF: plane at z = 0, statics as world geoms, boxes as free bodies."""
    mu = scene["friction"]["box"]
    mu_fixed = scene["friction"]["fixed"]
    flag = '<flag sleep="enable"/>' if sleep else ""
    out = [
        '<mujoco model="bench-high-pallet">',
        f'  <option timestep="{scene["timestep_s"]}" gravity="{" ".join(map(str, scene["gravity"]))}">{flag}</option>',
        "  <worldbody>",
        f'    <geom name="floor" type="plane" size="20 20 0.1" friction="{mu_fixed} 0.005 0.0001"/>',
    ]
    for s in scene["statics"]:
        p = s["pose"]
        shape = s["shape"]
        if shape["kind"] == "box":
            size = " ".join(map(str, shape["half_extents"]))
            kind = "box"
        else:
            size = f'{shape["radius"]} {shape["half_height"]}'
            kind = "cylinder"
        out.append(
            f'    <geom name="{s["name"]}" type="{kind}" size="{size}" '
            f'pos="{" ".join(map(str, p["pos"]))}" quat="{" ".join(map(str, p["quat_wxyz"]))}" '
            f'friction="{mu_fixed} 0.005 0.0001"/>'
        )
    for b in scene["boxes"]:
        p = b["pose"]
        half = " ".join(str(s / 2.0) for s in b["size"])
        out += [
            f'    <body name="{b["name"]}" pos="{" ".join(map(str, p["pos"]))}" '
            f'quat="{" ".join(map(str, p["quat_wxyz"]))}">',
            "      <freejoint/>",
            f'      <inertial pos="0 0 0" mass="{b["mass"]}" diaginertia="{" ".join(map(str, b["inertia"]))}"/>',
            f'      <geom type="box" size="{half}" friction="{mu} 0.005 0.0001"/>',
            "    </body>",
        ]
    out += ["  </worldbody>", "</mujoco>"]
    return "\n".join(out)


def run_mujoco(scene: dict, sleep: bool) -> dict:
    model = mujoco.MjModel.from_xml_string(mjcf(scene, sleep))
    data = mujoco.MjData(model)
    dt = model.opt.timestep
    names = [b["name"] for b in scene["boxes"]]
    body = {n: model.body(n).id for n in names}
    layout = np.array([b["pose"]["pos"] for b in scene["boxes"]])
    mujoco.mj_forward(model, data)
    sched = scene["schedule"]
    removal = [(r["t"], r["name"]) for r in sched["removal"]]
    end_removal = (removal[-1][0] + sched["removal_interval_s"]) if removal else sched["settle_s"]
    ends = [("settle", sched["settle_s"]), ("removal", end_removal), ("rest", end_removal + sched["rest_s"])]
    removed = set()
    nxt = 0
    step = 0
    phases = []
    deepest = 0.0
    settled = None
    for name, end in ends:
        wall = 0.0
        first = step
        while step * dt < end - 1e-9:
            while nxt < len(removal) and removal[nxt][0] <= step * dt + 1e-9:
                n = removal[nxt][1]
                b = body[n]
                g = model.body_geomadr[b]
                model.geom_contype[g] = 0
                model.geom_conaffinity[g] = 0
                j = model.jnt_qposadr[model.body_jntadr[b]]
                v = model.jnt_dofadr[model.body_jntadr[b]]
                data.qpos[j : j + 3] = [100.0 + 2.0 * nxt, 0.0, 1.0]
                data.qvel[v : v + 6] = 0.0
                removed.add(n)
                nxt += 1
            t0 = time.perf_counter()
            mujoco.mj_step(model, data)
            wall += time.perf_counter() - t0
            step += 1
            if data.ncon:
                deepest = max(deepest, float(-data.contact.dist[: data.ncon].min()))
        sim_s = (step - first) * dt
        phases.append({"name": name, "sim_s": sim_s, "wall_s": wall, "real_time_factor": sim_s / wall})
        if name == "settle":
            settled = np.array([data.xpos[body[n]].copy() for n in names])
    final = np.array([data.xpos[body[n]].copy() for n in names])
    kept = [i for i, n in enumerate(names) if n not in removed]
    sink = layout[kept, 2] - settled[kept, 2]
    moved = np.linalg.norm(final[kept] - settled[kept], axis=1)
    sim_total = step * dt
    wall = sum(p["wall_s"] for p in phases)
    return {
        "engine": f"MuJoCo {mujoco.__version__}",
        "settings": "defaults, sleeping islands on" if sleep else "defaults (Newton, pyramidal cones, no sleeping)",
        "boxes": len(names),
        "phases": phases,
        "sim_s": sim_total,
        "wall_s": wall,
        "real_time_factor": sim_total / wall,
        "sink_max_m": float(sink.max()),
        "sink_mean_m": float(sink.mean()),
        "max_penetration_m": deepest,
        "moved_by_removal_max_m": float(moved.max()),
    }


def run_palletwin(binary: str, sleep: bool, scene_out: Path | None) -> dict:
    cmd = [binary, "bench", "settle"]
    if not sleep:
        cmd.append("--no-sleep")
    if scene_out is not None:
        cmd += ["--scene-out", str(scene_out)]
    done = subprocess.run(cmd, check=True, capture_output=True, text=True)
    return json.loads(done.stdout)


def median_row(rounds: list[dict]) -> dict:
    """The first round's row with every time replaced by the median over the rounds (the
    physics is deterministic: the other numbers are the same in every round)."""
    row = json.loads(json.dumps(rounds[0]))
    row["wall_s"] = float(np.median([r["wall_s"] for r in rounds]))
    row["real_time_factor"] = float(np.median([r["real_time_factor"] for r in rounds]))
    row["real_time_factor_range"] = [min(r["real_time_factor"] for r in rounds), max(r["real_time_factor"] for r in rounds)]
    for k, p in enumerate(row["phases"]):
        p["real_time_factor"] = float(np.median([r["phases"][k]["real_time_factor"] for r in rounds]))
        p["wall_s"] = float(np.median([r["phases"][k]["wall_s"] for r in rounds]))
    row["rounds"] = len(rounds)
    return row


def table(rows: list[dict]) -> str:
    out = [
        "| engine | settings | stand 2 s | take 7 boxes | stand 2 s | whole (min-max) | settled (max / mean) | deepest contact | kept boxes moved |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        ph = {p["name"]: p["real_time_factor"] for p in r["phases"]}
        out.append(
            f'| {r["engine"]} | {r["settings"]} | {ph["settle"]:.1f}x | {ph["removal"]:.1f}x | {ph["rest"]:.1f}x '
            f'| {r["real_time_factor"]:.1f}x ({r["real_time_factor_range"][0]:.1f}-{r["real_time_factor_range"][1]:.1f}) | {r["sink_max_m"] * 1e3:.2f} / {r["sink_mean_m"] * 1e3:.2f} mm '
            f'| {r["max_penetration_m"] * 1e3:.2f} mm | {r["moved_by_removal_max_m"] * 1e3:.2f} mm |'
        )
    return "\n".join(out)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    target = os.environ.get("CARGO_TARGET_DIR", str(Path.home() / ".cache/palletwin/target"))
    ap.add_argument("--palletwin", default=f"{target}/release/palletwin", help="the palletwin binary")
    ap.add_argument("--core", type=int, default=1, help="CPU to pin both engines to (-1: no pinning)")
    ap.add_argument("--rounds", type=int, default=3, help="runs of each engine; times are medians")
    ap.add_argument("--out", type=Path, help="write scene.json, results.json and table.md here")
    a = ap.parse_args()
    if not Path(a.palletwin).is_file():
        print(f"{a.palletwin}: no palletwin binary; fix: cargo build --release, or --palletwin PATH", file=sys.stderr)
        return 2
    if a.core >= 0:
        # Inherited by the palletwin child too.
        os.sched_setaffinity(0, {a.core})
    out = a.out or Path(tempfile.mkdtemp(prefix="mujoco_side_by_side."))
    out.mkdir(parents=True, exist_ok=True)
    scene_path = out / "scene.json"
    run_palletwin(a.palletwin, True, scene_path)
    scene = json.loads(scene_path.read_text())
    runs = [
        lambda: run_palletwin(a.palletwin, True, None),
        lambda: run_palletwin(a.palletwin, False, None),
        lambda: run_mujoco(scene, False),
        lambda: run_mujoco(scene, True),
    ]
    # Rounds alternate the engines, so a slow minute of the machine hits all of them.
    rounds = [[run() for run in runs] for _ in range(a.rounds)]
    rows = [median_row([r[k] for r in rounds]) for k in range(len(runs))]
    text = table(rows)
    ratio_default = rows[0]["real_time_factor"] / rows[2]["real_time_factor"]
    ratio_same = rows[1]["real_time_factor"] / rows[2]["real_time_factor"]
    ratio_sleep = rows[0]["real_time_factor"] / rows[3]["real_time_factor"]
    text += (
        f"\n\npalletwin (its own settings) / MuJoCo defaults: {ratio_default:.1f}x; "
        f"both without sleeping: {ratio_same:.2f}x; both with sleeping: {ratio_sleep:.2f}x "
        f"({len(scene['boxes'])} boxes, timestep {scene['timestep_s']} s, CPU {a.core})\n"
    )
    (out / "results.json").write_text(json.dumps(rows, indent=2))
    (out / "table.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
