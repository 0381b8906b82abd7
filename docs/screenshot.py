"""Render a palletwin recording to PNG with the headless Rerun viewer (no GPU needed).

Setup once:  python3 -m venv .venv-rerun && .venv-rerun/bin/pip install rerun-sdk==0.36.3
                 # (numpy, pillow and pyarrow, also used here, come with rerun-sdk)
             apt-get install -y mesa-vulkan-drivers      # lavapipe, software Vulkan
Use:         PATH=.venv-rerun/bin:$PATH .venv-rerun/bin/python docs/screenshot.py REC.rrd OUT.png [SETTLE_S]

Example:     cd /path/to/palletwin && PATH=.venv-rerun/bin:$PATH timeout 300 \
                 .venv-rerun/bin/python docs/screenshot.py recordings/default.rrd docs/default-episode.png

The recording's chunks are replayed into a fresh headless viewer (on a free port, so a viewer left
running elsewhere is never reused) under the recording's own application and recording id, so the
viewer shows it as one recording. The blueprint shows the 3D cell (origin /world) next to the
flange torque and vacuum plots (the whole episode on the x axis, in simulated seconds) and the
event log. The 3D camera (EyeControls3D) frames the scene's static solids and the mobile base's
poses from the front left and above, so a cart, rack or TAMP cell each fills the view. The time panel follows the latest
data, so once everything is ingested the time cursor sits on the last tick.

Waiting: SETTLE_S (default 5) seconds after the data has been flushed to the viewer, whole-window
screenshots are taken every few seconds until two in a row show the same picture (the viewer has
finished ingesting and the cursor has stopped moving), or until the time budget runs out
(SCREENSHOT_BUDGET_S, default 240 s; a software-rendered frame can take seconds on a busy machine).
Each screenshot is written by the viewer into a scratch folder, and only read once it is a complete
PNG whose size has stopped changing: the viewer writes the file a moment after save_screenshot()
returns, and it writes it twice (truncate, then rewrite), so the file can briefly be 0 bytes or
cut short. OUT.png is then written atomically. Exit status: 0 on a settled picture; 2 if the budget
ran out first (OUT.png then holds the last complete screenshot); 1 if no screenshot came back.
"""

from __future__ import annotations

import io
import os
import shutil
import socket
import sys
import tempfile
import time

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import rerun as rr
import rerun.blueprint as rrb
from PIL import Image
from rerun.experimental import RrdReader, ViewerClient, send_chunks

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
PNG_END = b"IEND\xaeB`\x82"  # the IEND chunk type and its CRC close every complete PNG
TIMELINE = "sim_time"  # plots and the time panel run on simulated seconds
# The camera looks at the scene's static solids from -x (a rack's open front), a little from -y and
# from above (Z up), at a
# distance that fits their bounding sphere: the cart cell, a rack cell and a TAMP table alike.
VIEW_DIRECTION = np.array([-1.0, -0.6, 0.55])
FIT = 0.75  # distance = FIT * the bounding box diagonal
SHOT_INTERVAL_S = 3.0  # between the screenshots that are compared
FILE_STABLE_S = 2.0  # a screenshot file must keep its size and mtime this long before it is read
PIXEL_TOLERANCE = 8  # per-channel difference (0-255) below which two pixels count as the same
SETTLED_FRACTION = 1e-4  # at most this share of differing pixels counts as "the same picture"


def log(msg: str) -> None:
    print(f"screenshot.py: {msg}", file=sys.stderr, flush=True)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def time_range(reader: RrdReader) -> tuple[float, float] | None:
    """First and last simulated time (s) over all chunks (None if there is no `sim_time`)."""
    lo = hi = None
    for chunk in reader.stream():
        if TIMELINE not in chunk.timeline_names:
            continue
        # A duration column is i64 nanoseconds; min_max has no duration kernel.
        ns = chunk.to_record_batch().column(TIMELINE).cast(pa.int64())
        mm = pc.min_max(ns)
        a, b = mm["min"].as_py(), mm["max"].as_py()
        if a is None:
            continue
        a, b = a * 1e-9, b * 1e-9
        lo = a if lo is None else min(lo, a)
        hi = b if hi is None else max(hi, b)
    return None if lo is None else (lo, hi)


def scene_bounds(reader: RrdReader) -> tuple[np.ndarray, np.ndarray] | None:
    """Axis-aligned bounds (m) of the static solids under /world/cell (each box grown to its
    bounding sphere), of the arm's links at the start and of every pose of the mobile base, if
    any; None if there are none."""
    points = []
    for chunk in reader.stream():
        path = chunk.entity_path
        batch = chunk.to_record_batch()
        names = batch.schema.names
        if path.startswith("/world/cell/") and "Boxes3D:centers" in names and "Boxes3D:half_sizes" in names:
            centers = batch.column("Boxes3D:centers").to_pylist()
            halves = batch.column("Boxes3D:half_sizes").to_pylist()
            for cs, hs in zip(centers, halves):
                for c, h in zip(cs or [], hs or []):
                    r = float(np.linalg.norm(h))
                    points += [np.array(c) - r, np.array(c) + r]
        elif path == "/world/robot/links" and "Capsules3D:translations" in names:
            # The arm where it starts (its links' capsule origins, world frame).
            first = next((ts for ts in batch.column("Capsules3D:translations").to_pylist() if ts), None)
            for t in first or []:
                points += [np.array(t) - 0.1, np.array(t) + 0.1]
        elif path == "/world/mobile_base" and "Transform3D:translation" in names:
            for ts in batch.column("Transform3D:translation").to_pylist():
                for t in ts or []:
                    points += [np.array(t) - 0.6, np.array(t) + [0.6, 0.6, 1.4]]  # base and arm
    if not points:
        return None
    return np.min(points, axis=0), np.max(points, axis=0)


def camera(bounds: tuple[np.ndarray, np.ndarray] | None) -> rrb.EyeControls3D:
    """An eye that frames `bounds` from VIEW_DIRECTION (the cart cell's if unknown)."""
    if bounds is None:
        return rrb.EyeControls3D(position=[1.0, -3.5, 2.4], look_target=[0.3, -0.1, 0.6])
    lo, hi = bounds
    target = (lo + hi) / 2
    distance = FIT * float(np.linalg.norm(hi - lo))
    eye = target + VIEW_DIRECTION / np.linalg.norm(VIEW_DIRECTION) * distance
    return rrb.EyeControls3D(position=eye.tolist(), look_target=target.tolist())


def blueprint(times: tuple[float, float] | None, eye: rrb.EyeControls3D) -> rrb.Blueprint:
    axis_x = None
    if times is not None:  # show the whole episode, not a window around the cursor
        axis_x = rrb.TimeAxis(
            view_range=rrb.TimeRange(
                start=rrb.TimeRangeBoundary.absolute(seconds=times[0]),
                end=rrb.TimeRangeBoundary.absolute(seconds=times[1]),
            )
        )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="cell", origin="/world", eye_controls=eye),
            rrb.Vertical(
                rrb.TimeSeriesView(name="flange torque (N m)", origin="/plots/torque", axis_x=axis_x),
                rrb.TimeSeriesView(name="vacuum (kPa)", origin="/plots/vacuum_kpa", axis_x=axis_x),
                rrb.TextLogView(name="events", origin="/log"),
                row_shares=[3, 2, 2],
            ),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline=TIMELINE, play_state="following", state="collapsed"),
        collapse_panels=True,
    )


def wait_for_png(path: str, deadline: float) -> bytes | None:
    """The bytes of `path` once it is a complete PNG that has stopped changing, or None at `deadline`."""
    last, since = None, time.monotonic()
    while time.monotonic() < deadline:
        try:
            st = os.stat(path)
            sig = (st.st_size, st.st_mtime_ns)
        except FileNotFoundError:
            sig = None
        now = time.monotonic()
        if sig != last:
            last, since = sig, now
        elif sig is not None and sig[0] > 0 and now - since >= FILE_STABLE_S:
            with open(path, "rb") as f:
                data = f.read()
            if data.startswith(PNG_MAGIC) and data.endswith(PNG_END):
                try:
                    Image.open(io.BytesIO(data)).load()
                    return data
                except Exception:  # noqa: BLE001 - not decodable yet: keep waiting
                    pass
            since = now  # looked complete by size but is not: wait for the next write
        time.sleep(0.1)
    return None


def pixels(data: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"), dtype=np.int16)


def same_picture(a: bytes, b: bytes) -> bool:
    pa, pb = pixels(a), pixels(b)
    if pa.shape != pb.shape:
        return False
    differing = (np.abs(pa - pb) > PIXEL_TOLERANCE).any(axis=2).mean()
    log(f"  {differing * 100:.3f}% of pixels changed since the previous screenshot")
    return differing <= SETTLED_FRACTION


def main() -> int:
    if len(sys.argv) not in (3, 4):
        print(__doc__, file=sys.stderr)
        return 64
    rrd, out = sys.argv[1], os.path.abspath(sys.argv[2])
    settle = float(sys.argv[3]) if len(sys.argv) > 3 else 5.0
    budget = float(os.environ.get("SCREENSHOT_BUDGET_S", "240"))
    deadline = time.monotonic() + budget

    reader = RrdReader(rrd)
    entry = reader.recordings()[0]
    times = time_range(reader)
    bounds = scene_bounds(reader)
    eye = camera(bounds)
    log(f"{rrd}: {entry.application_id}/{entry.recording_id}, sim_time {times} s, scene {bounds}")

    # The venv's `rerun` if this interpreter has one next to it, else whatever is on PATH.
    exe = os.path.join(os.path.dirname(sys.executable), "rerun")
    exe = exe if os.access(exe, os.X_OK) else shutil.which("rerun")
    scratch = tempfile.mkdtemp(prefix="rr-screenshot-")
    status, best = 1, None
    try:
        with ViewerClient.spawn(
            headless=True, port=free_port(), memory_limit="4GiB", executable_path=exe
        ) as viewer:
            rec = rr.RecordingStream(entry.application_id, recording_id=entry.recording_id)
            rec.connect_grpc(url=viewer.url)
            try:
                rec.send_blueprint(blueprint(times, eye))
                send_chunks(reader.stream(store=entry), recording=rec)  # blocks until all are queued
                rec.flush(timeout_sec=max(1.0, deadline - time.monotonic()))
                log(f"recording sent; settling {settle:g} s")
                time.sleep(settle)

                n = 0
                while time.monotonic() < deadline:
                    n += 1
                    # a new file each time, so the viewer's late rewrite of a shot lands there
                    path = os.path.join(scratch, f"shot-{n}.png")
                    t0 = time.monotonic()
                    viewer.save_screenshot(path)
                    data = wait_for_png(path, deadline)
                    if data is None:
                        log(f"screenshot {n}: no complete PNG before the deadline")
                        break
                    log(f"screenshot {n}: {len(data)} bytes after {time.monotonic() - t0:.1f} s")
                    if best is not None and same_picture(best, data):
                        best, status = data, 0
                        break
                    best = data
                    time.sleep(SHOT_INTERVAL_S)
            finally:
                # while the viewer still runs: a stream left connected to nothing hangs at exit
                rec.disconnect()
    finally:
        shutil.rmtree(scratch, ignore_errors=True)

    if best is None:
        log("no screenshot came back from the viewer")
        return 1
    if status != 0:
        status = 2
        log(f"the picture did not settle within {budget:g} s; writing the last screenshot anyway")
    tmp = out + ".tmp"
    with open(tmp, "wb") as f:
        f.write(best)
    os.replace(tmp, out)
    log(f"wrote {out} ({len(best)} bytes)")
    return status


if __name__ == "__main__":
    sys.exit(main())
