#!/usr/bin/env python3
"""ur_rtde's forceMode pushes a held box against the peg, as an integrator writes it (issue 27).

Run against `palletwin serve scenarios/ur-rtde-peg.toml` (scripts/ur_rtde_check.sh does): one
empty box alone on the source pallet and a peg 8 cm from its +x side. With SDU's ur_rtde 1.6.5
the script sets the tool centre point (the PXT's cup plane), moves the arm over the box with a
moveJ (the joint target from `palletwin kin ik`, the integrator's offline tool), descends with
moveL until the cups touch, switches the vacuum on (DO0) and waits for "part present" (DI1),
lifts the box 3 cm, zeroes the F/T sensor and pushes along base +x in force mode (20 N wanted,
0.05 m/s at most) until the sensor reads the contact. It checks that the box stopped at the
peg, where the cell's geometry puts it, and that the force reached the wanted 20 N; then it
backs off, puts the box down and releases it.

Every pose is in the robot's base frame (UR's), in metres and rotation vectors.
"""

import argparse
import faulthandler
import json
import math
import subprocess
import sys
import time

# The helpers of the main check (same folder).
from ur_rtde_check import CheckFailed, check, wait_for

# The cell (scenarios/ur-rtde-peg.toml), world frame: the robot base is at (0.41, 0, 1.05),
# not turned, so base = world - BASE.
BASE = (0.41, 0.0, 1.05)
BOX_CENTRE = (0.5, -0.85, 0.144 + 0.1)
BOX_SIZE = (0.315, 0.23, 0.2)
PEG_XY = (0.7525, -0.85)
PEG_RADIUS = 0.015
# Schmalz PXT: flange to the cup plane (robots::PXT_CUP_PLANE).
TCP_OFFSET = [0.0, 0.0, 0.10, 0.0, 0.0, 0.0]
# Tool z straight down, tool x along base x: a half turn about base x.
DOWN = [math.pi, 0.0, 0.0]
PUSH_FORCE = 20.0
LIFT = 0.03


def log(msg):
    print(f"ur_rtde_peg_check: {msg}", flush=True)


def to_base(p):
    return [p[0] - BASE[0], p[1] - BASE[1], p[2] - BASE[2]]


def flange_of(tcp_pose):
    """The flange pose of a TCP pose whose tool z is straight down (TCP_OFFSET along it)."""
    return [tcp_pose[0], tcp_pose[1], tcp_pose[2] + TCP_OFFSET[2]] + tcp_pose[3:]


def ik_nearest(palletwin, flange_pose, near):
    """Joint positions for a flange pose, from `palletwin kin ik`, nearest `near`."""
    rv = flange_pose[3:]
    angle = math.sqrt(sum(v * v for v in rv))
    axis = [v / angle for v in rv] if angle > 0 else [1.0, 0.0, 0.0]
    s = math.sin(angle / 2.0)
    quat = [math.cos(angle / 2.0)] + [a * s for a in axis]
    out = subprocess.run(
        [palletwin, "kin", "ik", "--robot", "ur10e",
         "--pose", ",".join(repr(v) for v in list(flange_pose[:3]) + quat), "--json"],
        check=True, capture_output=True, text=True).stdout
    solutions = json.loads(out)["solutions"]
    check(solutions, f"no IK for the flange at {flange_pose}")
    return min(solutions, key=lambda q: max(abs(a - b) for a, b in zip(q, near)))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--palletwin", required=True, help="the palletwin binary (for kin ik)")
    ap.add_argument("--timeout", type=float, default=90.0)
    args = ap.parse_args()
    faulthandler.dump_traceback_later(args.timeout, exit=True)
    import rtde_control
    import rtde_io
    import rtde_receive

    r = rtde_receive.RTDEReceiveInterface(args.host)
    io = rtde_io.RTDEIOInterface(args.host)
    c = rtde_control.RTDEControlInterface(args.host)
    try:
        check(c.setTcp(TCP_OFFSET), "setTcp returned False")
        top = to_base((BOX_CENTRE[0], BOX_CENTRE[1], BOX_CENTRE[2] + BOX_SIZE[2] / 2.0))
        above = [top[0], top[1], top[2] + 0.10] + DOWN
        q = ik_nearest(args.palletwin, flange_of(above), r.getActualQ())
        check(c.moveJ(q, 1.0, 1.4), "moveJ over the box returned False")
        tcp = list(r.getActualTCPPose())
        log(f"moveJ over the box: TCP at {[round(v, 4) for v in tcp[:3]]} m "
            f"({1e3 * math.dist(tcp[:3], above[:3]):.2f} mm from the target)")
        check(math.dist(tcp[:3], above[:3]) < 2e-3, "moveJ over the box missed by > 2 mm")

        # Down until the cups touch the top: the cups' lips stand below the cup plane.
        check(c.moveL([top[0], top[1], top[2] + 0.002] + DOWN, 0.1, 0.5), "moveL down returned False")
        check(io.setStandardDigitalOut(0, True), "setStandardDigitalOut(0, True) returned False")
        sealed = wait_for(lambda: r.getActualDigitalInputBits() & 0b10, 1.5)
        check(sealed is not None, f"no part present (DI1) 1.5 s after the vacuum: inputs "
              f"{r.getActualDigitalInputBits():#x}")
        log(f"vacuum on: part present (DI1) after {1e3 * sealed:.0f} ms")

        lifted = [top[0], top[1], top[2] + LIFT] + DOWN
        check(c.moveL(lifted, 0.1, 0.5), "moveL lift returned False")
        check(r.getActualDigitalInputBits() & 0b10, "the box was lost in the lift")
        check(c.zeroFtSensor(), "zeroFtSensor returned False")
        time.sleep(0.2)

        x0, ts0 = r.getActualTCPPose()[0], r.getTimestamp()
        check(c.forceMode([0.0] * 6, [1, 0, 0, 0, 0, 0], [PUSH_FORCE, 0, 0, 0, 0, 0], 2,
                          [0.05, 0.05, 0.05, 0.5, 0.5, 0.5]), "forceMode returned False")
        # Contact: the sensor reads the peg pushing back along -x.
        touched = wait_for(lambda: r.getActualTCPForce()[0] < -0.5 * PUSH_FORCE, 5.0)
        check(touched is not None, "forceMode: no contact force within 5 s")
        time.sleep(0.5)
        held = r.getActualTCPForce()[0]
        x1, ts1 = r.getActualTCPPose()[0], r.getTimestamp()
        check(c.forceModeStop(), "forceModeStop returned False")
        # Where the box's +x face meets the peg: the box centred under the TCP.
        expected = to_base((PEG_XY[0] - PEG_RADIUS - BOX_SIZE[0] / 2.0, 0.0, 0.0))[0]
        log(f"forceMode {PUSH_FORCE:.0f} N along +x: contact after {touched:.2f} s, the TCP "
            f"travelled {1e3 * (x1 - x0):.1f} mm in {ts1 - ts0:.2f} s and stopped at "
            f"x {x1:.4f} m (the box's face at the peg: {expected:.4f} m, "
            f"{1e3 * (x1 - expected):+.1f} mm); force x {held:.1f} N")
        check(abs(x1 - expected) < 5e-3, f"the box stopped {1e3 * (x1 - expected):+.1f} mm from the peg")
        check(abs(-held - PUSH_FORCE) < 0.25 * PUSH_FORCE,
              f"force mode held {-held:.1f} N against the peg, not {PUSH_FORCE:.0f}")
        check(r.getActualDigitalInputBits() & 0b10, "the box was lost against the peg")

        back = list(r.getActualTCPPose())
        back[0] -= 0.03
        check(c.moveL(back, 0.1, 0.5), "moveL back off the peg returned False")
        down = back[:2] + [top[2] + 0.003] + back[3:]
        check(c.moveL(down, 0.1, 0.5), "moveL down to put the box back returned False")
        check(io.setStandardDigitalOut(0, False), "setStandardDigitalOut(0, False) returned False")
        time.sleep(0.3)
        check(c.moveL(down[:2] + [top[2] + 0.10] + down[3:], 0.2, 0.5), "moveL up returned False")
        check(not r.getActualDigitalInputBits() & 0b10, "the box still hangs on the cups")
        log("the box is back on the pallet, released")
        c.stopScript()
    finally:
        for iface in (c, io, r):
            try:
                iface.disconnect()
            except Exception:
                pass
    log("OK")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except CheckFailed as e:
        print(f"ur_rtde_peg_check: FAILED: {e}", file=sys.stderr)
        sys.exit(1)
