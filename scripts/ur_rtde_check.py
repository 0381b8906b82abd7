#!/usr/bin/env python3
"""Drive palletwin's virtual UR controller with the real ur_rtde client (PyPI ur-rtde==1.6.5).

Run against a `palletwin serve` on 127.0.0.1 (default scenario, default ports: ur_rtde
hard-codes 30004). `scripts/ur_rtde_check.sh` starts the server and runs this; run it by hand
with the venv's python when a server is already up. Every step prints what it read; the first
failure prints `FAIL: ...` and exits 1.

Options: --host (127.0.0.1), --home "q0,...,q5" (the default scenario's home, rad),
--timeout SECONDS (if the whole check takes longer, a hang: dump every thread's stack and exit
non-zero)."""

import argparse
import faulthandler
import math
import sys
import time

# The default scenario's start pose: world::RobotModelId::default_home for the UR10e
# (scenarios/default.toml sets no [robot] home).
DEFAULT_HOME = [0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0]
Q_TOL = 1e-3  # rad

T0 = time.monotonic()


class CheckFailed(Exception):
    pass


def log(msg):
    print(f"[{time.monotonic() - T0:7.3f} s] {msg}", flush=True)


def check(cond, msg):
    if not cond:
        raise CheckFailed(msg)


def fmt(v, digits=4):
    return "[" + ", ".join(f"{x:.{digits}f}" for x in v) + "]"


def finite6(v, what):
    v = list(v)
    check(len(v) == 6, f"{what}: expected 6 values, got {len(v)}: {v}")
    check(all(math.isfinite(x) for x in v), f"{what}: non-finite value in {v}")
    return v


def max_err(a, b):
    return max(abs(x - y) for x, y in zip(a, b))


def wait_for(pred, timeout, period=0.002):
    """Poll `pred` until true; returns the seconds it took, or None on timeout."""
    start = time.monotonic()
    while time.monotonic() - start < timeout:
        if pred():
            return time.monotonic() - start
        time.sleep(period)
    return None


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--home", default=",".join(repr(x) for x in DEFAULT_HOME))
    ap.add_argument("--timeout", type=float, default=90.0)
    args = ap.parse_args()
    home = [float(x) for x in args.home.split(",")]
    check(len(home) == 6, f"--home needs 6 values, got {args.home!r}")
    # A hang anywhere (a client call that never returns) dumps every thread's stack and exits.
    faulthandler.dump_traceback_later(args.timeout, exit=True)

    try:
        import rtde_control
        import rtde_io
        import rtde_receive
    except ImportError as e:
        raise CheckFailed(f"cannot import ur_rtde ({e}): pip install ur-rtde==1.6.5") from e

    r = io = c = None
    try:
        # --- Receive: 58 default outputs at 500 Hz ---------------------------------------
        t = time.monotonic()
        r = rtde_receive.RTDEReceiveInterface(args.host)
        log(f"RTDEReceiveInterface connected in {1e3 * (time.monotonic() - t):.1f} ms")
        check(r.isConnected(), "receive interface: not connected")

        q0 = finite6(r.getActualQ(), "getActualQ")
        err = max_err(q0, home)
        log(f"getActualQ = {fmt(q0)} (home {fmt(home)}, max error {err:.2e} rad)")
        check(err <= Q_TOL, f"getActualQ is {err:.2e} rad from the scenario's home (> {Q_TOL})")

        ts0 = r.getTimestamp()
        wall0 = time.monotonic()
        time.sleep(0.5)
        ts1 = r.getTimestamp()
        wall1 = time.monotonic()
        q1 = finite6(r.getActualQ(), "getActualQ")
        rate = (ts1 - ts0) / (wall1 - wall0)
        log(f"getTimestamp {ts0:.3f} s -> {ts1:.3f} s over {wall1 - wall0:.3f} s of wall time "
            f"(x{rate:.2f} real time)")
        check(math.isfinite(ts0) and ts1 > ts0, f"timestamp does not advance: {ts0} -> {ts1}")
        check(0.5 < rate < 2.0, f"timestamp runs at x{rate:.2f} real time, expected ~x1")
        log(f"getActualQ after 0.5 s idle: moved {max_err(q1, q0):.2e} rad")
        check(max_err(q1, q0) <= 1e-4, "the arm moves while nothing commands it")
        log(f"robot mode {r.getRobotMode()}, safety mode {r.getSafetyMode()}, "
            f"runtime state {r.getRuntimeState()}")

        # --- IO: DO0 = GCPi vacuum on; DI0 = vacuum error, DI1 = part present --------------
        t = time.monotonic()
        io = rtde_io.RTDEIOInterface(args.host)
        log(f"RTDEIOInterface connected in {1e3 * (time.monotonic() - t):.1f} ms")

        di = r.getActualDigitalInputBits()
        log(f"digital inputs before: {di:#x}, outputs before: {r.getActualDigitalOutputBits():#x}")
        check(di & 0b11 == 0, f"DI0/DI1 set before the vacuum was switched on: {di:#x}")

        check(io.setStandardDigitalOut(0, True), "setStandardDigitalOut(0, True) returned False")
        t_on = time.monotonic()
        dt_do = wait_for(lambda: r.getActualDigitalOutputBits() & 1, 1.0)
        check(dt_do is not None, "DO0 set but bit 0 of getActualDigitalOutputBits stays clear")
        log(f"DO0 on: getActualDigitalOutputBits = {r.getActualDigitalOutputBits():#x} "
            f"after {1e3 * dt_do:.1f} ms")
        # No part at the cups: DI1 (part present) is never reached, so the GCPi raises DI0
        # (error) once DO0 has been on for 1 s (sim/src/suction.rs, error_timeout).
        time.sleep(0.7)
        di = r.getActualDigitalInputBits()
        check(di & 1 == 0, f"DI0 (vacuum error) already set 0.7 s after DO0: {di:#x}")
        check(wait_for(lambda: r.getActualDigitalInputBits() & 1, 2.0) is not None,
              "DO0 on without a part, but DI0 (vacuum error) is not raised within 2.7 s")
        dt_err = time.monotonic() - t_on
        di = r.getActualDigitalInputBits()
        log(f"DI0 (vacuum error) raised {dt_err:.3f} s after DO0 on: "
            f"getActualDigitalInputBits = {di:#x}")
        check(0.8 <= dt_err <= 1.5, f"DI0 came after {dt_err:.3f} s, expected ~1 s")
        check(di & 2 == 0, f"DI1 (part present) set with no part at the cups: {di:#x}")

        check(io.setStandardDigitalOut(0, False), "setStandardDigitalOut(0, False) returned False")
        # DO0 off: the generator resets its error at once (suction.rs: error = false).
        cleared = wait_for(lambda: r.getActualDigitalOutputBits() & 1 == 0
                           and r.getActualDigitalInputBits() & 1 == 0, 1.0)
        check(cleared is not None,
              f"DO0 off, but outputs {r.getActualDigitalOutputBits():#x} / inputs "
              f"{r.getActualDigitalInputBits():#x} do not clear bit 0")
        log(f"DO0 off: outputs {r.getActualDigitalOutputBits():#x}, inputs "
            f"{r.getActualDigitalInputBits():#x} after {1e3 * cleared:.1f} ms")

        # --- Control: upload of the rtde_control script, then motion ------------------------
        t = time.monotonic()
        c = rtde_control.RTDEControlInterface(args.host)
        log(f"RTDEControlInterface connected (script uploaded and PLAYING) in "
            f"{1e3 * (time.monotonic() - t):.1f} ms")
        check(c.isConnected(), "control interface: not connected")
        check(c.isProgramRunning(), "control script not running after connect")
        check(r.getRuntimeState() == 2, f"runtime_state {r.getRuntimeState()}, expected 2")

        target = [h + 0.2 for h in home]
        t = time.monotonic()
        ok = c.moveJ(target, 1.05, 1.4)
        dt_move = time.monotonic() - t
        q = finite6(r.getActualQ(), "getActualQ")
        err = max_err(q, target)
        log(f"moveJ({fmt(target)}, 1.05, 1.4) -> {ok} in {dt_move:.3f} s; "
            f"getActualQ = {fmt(q)} (max error {err:.2e} rad)")
        check(ok, "moveJ returned False")
        check(err <= Q_TOL, f"after moveJ the arm is {err:.2e} rad from the target (> {Q_TOL})")

        # servoJ at 500 Hz as in ur_rtde's examples/py/servoj_example.py: joint 0 +0.1 rad.
        velocity, acceleration, dt, lookahead, gain = 0.5, 0.5, 1.0 / 500, 0.1, 300
        servo_q = list(q)
        start_q0 = q[0]
        n = 500
        t = time.monotonic()
        for _ in range(n):
            t_start = c.initPeriod()
            check(c.servoJ(servo_q, velocity, acceleration, dt, lookahead, gain),
                  "servoJ returned False")
            servo_q[0] += 0.0002
            c.waitPeriod(t_start)
        dt_servo = time.monotonic() - t
        # The servo keeps tracking its last target until servoStop.
        time.sleep(0.5)
        q = finite6(r.getActualQ(), "getActualQ")
        last_target = servo_q[0] - 0.0002
        log(f"servoJ: {n} set-points in {dt_servo:.3f} s ({n / dt_servo:.0f} Hz); joint 0 "
            f"{start_q0:.4f} -> {q[0]:.4f} rad (last target {last_target:.4f}, "
            f"error {abs(q[0] - last_target):.2e})")
        check(abs(q[0] - last_target) <= 5e-3,
              f"servoJ: joint 0 at {q[0]:.4f}, last target {last_target:.4f}")
        check(c.servoStop(), "servoStop returned False")
        log(f"servoStop -> True, isSteady {c.isSteady()}")

        # speedJ: joint 5 to 0.2 rad/s at 0.5 rad/s^2 (a 0.4 s ramp), run for 1 s in all,
        # then speedStop(10): 0.04 + 0.12 + 0.002 = 0.162 rad on a UR. The twin brakes no
        # harder than its joint acceleration limit (robots/src/model.rs: the speed limit per
        # second, pi rad/s^2 for the wrist), which adds 4 mrad.
        # Times are the controller's (getTimestamp): a loaded machine may run it slower than
        # the wall clock.
        q_before = finite6(r.getActualQ(), "getActualQ")
        qd = [0.0, 0.0, 0.0, 0.0, 0.0, 0.2]
        ts_start = r.getTimestamp()
        check(c.speedJ(qd, 0.5, 0.0), "speedJ returned False")
        time.sleep(0.2)
        qd_ramp, ts_ramp = finite6(r.getActualQd(), "getActualQd"), r.getTimestamp()
        time.sleep(0.8)
        qd_full = finite6(r.getActualQd(), "getActualQd")
        check(c.speedStop(), "speedStop returned False")
        ts_stop = r.getTimestamp()  # speedStop returns once the script has taken it
        time.sleep(0.3)
        q_after = finite6(r.getActualQ(), "getActualQ")
        qd_after = finite6(r.getActualQd(), "getActualQd")
        moved = q_after[5] - q_before[5]
        ramp_expected = min(0.2, 0.5 * (ts_ramp - ts_start))
        ran = ts_stop - ts_start
        expected = 0.5 * 0.2 * 0.4 + 0.2 * (ran - 0.4) + 0.2 ** 2 / (2 * 10)
        twin = expected - 0.2 ** 2 / (2 * 10) + 0.2 ** 2 / (2 * math.pi)
        log(f"speedJ({fmt(qd, 1)}, 0.5): joint 5 at {qd_ramp[5]:.3f} rad/s after "
            f"{ts_ramp - ts_start:.3f} s (UR: {ramp_expected:.3f}), {qd_full[5]:.3f} rad/s "
            f"after ~1 s; speedStop at {ran:.3f} s -> moved {moved:.4f} rad (UR: {expected:.4f}, "
            f"twin's braking limit: {twin:.4f}), "
            f"now {max(abs(v) for v in qd_after):.1e} rad/s")
        # Tolerances: ~40 ms of command latency on a loaded machine; without the ramp the
        # speed would be 0.2 at once and the joint would move 0.04 rad further.
        check(abs(qd_ramp[5] - ramp_expected) < 0.02,
              f"speedJ: joint 5 at {qd_ramp[5]:.3f} rad/s on its 0.5 rad/s^2 ramp, "
              f"expected {ramp_expected:.3f}")
        check(abs(qd_full[5] - 0.2) < 0.01, f"speedJ: joint 5 at {qd_full[5]:.3f} rad/s, not 0.2")
        check(abs(moved - twin) < 0.01,
              f"speedJ: joint 5 moved {moved:.4f} rad, expected {twin:.4f}")
        check(max(abs(v) for v in qd_after) < 1e-3, f"speedStop: the arm still moves {qd_after}")

        f = finite6(r.getActualTCPForce(), "getActualTCPForce")
        log(f"getActualTCPForce = {fmt(f, 3)}")

        # --- Drives: currents, temperatures and voltages follow the arm's state --------------
        current = finite6(r.getActualCurrent(), "getActualCurrent")
        temps = finite6(r.getJointTemperatures(), "getJointTemperatures")
        volts, amps = r.getActualRobotVoltage(), r.getActualRobotCurrent()
        log(f"getActualCurrent = {fmt(current, 2)} A, getJointTemperatures = {fmt(temps, 1)} C, "
            f"robot {volts:.2f} V / {amps:.2f} A")
        # At home the forearm is out horizontally: the shoulder and elbow carry it.
        check(abs(current[1]) > 0.5 and abs(current[2]) > 0.5,
              f"getActualCurrent: shoulder and elbow carry the forearm, but read {current}")
        check(all(20.0 < x < 80.0 for x in temps), f"getJointTemperatures: {temps}")
        check(40.0 < volts <= 48.0 and amps > 0.0, f"robot voltage {volts} V, current {amps} A")

        # --- Speed slider: setSpeedSlider(0.5) makes the same moveJ take twice as long -------
        # 0.6 rad on joint 0 there and back (1.3 s at full speed), timed on the controller's
        # clock; the arm settles on its target in ~0.1 s after either, so the ratio is ~1.9.
        check(c.moveJ(home, 1.05, 1.4), "moveJ home returned False")
        far = list(home)
        far[0] += 0.6
        ts_full = r.getTimestamp()
        check(c.moveJ(far, 1.05, 1.4), "moveJ at full speed returned False")
        ctrl_full = r.getTimestamp() - ts_full
        check(io.setSpeedSlider(0.5), "setSpeedSlider(0.5) returned False")
        check(wait_for(lambda: abs(r.getSpeedScaling() - 0.5) < 1e-9, 1.0) is not None,
              f"getSpeedScaling reads {r.getSpeedScaling()} after setSpeedSlider(0.5)")
        ts_slow = r.getTimestamp()
        ok = c.moveJ(home, 1.05, 1.4)
        ctrl_slow = r.getTimestamp() - ts_slow
        ratio = ctrl_slow / ctrl_full
        log(f"speed slider 0.5: getSpeedScaling {r.getSpeedScaling():.2f}, moveJ back took "
            f"{ctrl_slow:.3f} s of controller time against {ctrl_full:.3f} s at 1.0 (x{ratio:.2f})")
        check(ok, "moveJ at half speed returned False")
        check(abs(ratio - 2.0) < 0.2, f"moveJ at speed slider 0.5 took x{ratio:.2f}, expected 2")
        check(io.setSpeedSlider(1.0), "setSpeedSlider(1.0) returned False")
        check(wait_for(lambda: abs(r.getSpeedScaling() - 1.0) < 1e-9, 1.0) is not None,
              "getSpeedScaling does not return to 1.0")

        # --- moveL: the TCP on a straight line to a pose 15 cm away --------------------------
        pose = list(r.getActualTCPPose())
        goal = [pose[0] + 0.1, pose[1] - 0.05, pose[2] - 0.1] + pose[3:]
        ok = c.moveL(goal, 0.25, 1.2)
        reached = list(r.getActualTCPPose())
        miss = math.dist(reached[:3], goal[:3])
        log(f"moveL({fmt(goal[:3])} m, 0.25, 1.2) -> {ok}; TCP at {fmt(reached[:3])} "
            f"({1e3 * miss:.3f} mm from the goal)")
        check(ok and miss < 1e-3, f"moveL arrived {1e3 * miss:.3f} mm from its goal")

        # --- forceMode: push 10 N down in free space (the tool descends at 2 cm/s), then stop.
        # Zero the F/T sensor first, as an integrator does: its bias is up to 5.5 N.
        check(c.zeroFtSensor(), "zeroFtSensor returned False")
        time.sleep(0.1)
        z0, ts0 = r.getActualTCPPose()[2], r.getTimestamp()
        check(c.forceMode([0.0] * 6, [0, 0, 1, 0, 0, 0], [0.0, 0.0, -10.0, 0.0, 0.0, 0.0], 2,
                          [0.1] * 6), "forceMode returned False")
        time.sleep(0.5)
        vz = r.getActualTCPSpeed()[2]
        check(c.forceModeStop(), "forceModeStop returned False")
        z1, ts1 = r.getActualTCPPose()[2], r.getTimestamp()
        mean_vz = (z1 - z0) / (ts1 - ts0)
        c.getJointTorques()  # a real-time command: the first reply may predate it
        time.sleep(0.05)
        log(f"forceMode 10 N down in free space: TCP speed z {vz:.4f} m/s, descended "
            f"{1e3 * (z0 - z1):.1f} mm in {ts1 - ts0:.3f} s ({mean_vz:.4f} m/s); "
            f"getJointTorques (external) = {fmt(c.getJointTorques(), 2)} N m")
        # 0.002 m/s per N: 10 N -> 2 cm/s; the sensor's 1.7 N noise, filtered, adds ~1 mm/s.
        check(abs(mean_vz + 0.02) < 0.004 and abs(vz + 0.02) < 0.006,
              f"forceMode: the free tool moves at {mean_vz:.4f} m/s on average "
              f"({vz:.4f} now), not -0.02")

        # --- An output the twin does not model is refused at setup, as a UR refuses one -----
        try:
            extra = rtde_receive.RTDEReceiveInterface(args.host, -1.0,
                                                      ["timestamp", "tool_temperature"])
            extra.disconnect()
            raise CheckFailed("tool_temperature (not modelled) was accepted")
        except RuntimeError as e:
            log(f"RTDEReceiveInterface(variables=[..., 'tool_temperature']) refused: {e}")

        # --- Protective stop: triggered, stops the program, unlocks only after 5 s ----------
        import dashboard_client
        dash = dashboard_client.DashboardClient(args.host)
        dash.connect()
        c.triggerProtectiveStop()
        stopped = wait_for(lambda: r.getSafetyMode() == 3, 1.0)
        check(stopped is not None, f"triggerProtectiveStop: safety mode {r.getSafetyMode()}")
        log(f"triggerProtectiveStop: safety mode 3 after {1e3 * stopped:.1f} ms; "
            f"{dash.safetystatus()}; runtime state {r.getRuntimeState()}")
        check(wait_for(lambda: r.getRuntimeState() != 2, 1.0) is not None,
              "the program runs on in protective stop")
        try:
            dash.unlockProtectiveStop()
            raise CheckFailed("the protective stop unlocked before 5 s")
        except RuntimeError as e:
            log(f"unlock at once refused: {e}")
        time.sleep(5.2)
        dash.unlockProtectiveStop()
        check(wait_for(lambda: r.getSafetyMode() == 1, 1.0) is not None,
              f"after the unlock the safety mode is {r.getSafetyMode()}")
        log(f"unlocked after 5 s: {dash.safetystatus()}")
        dash.disconnect()

        # --- The script again, then stopScript -------------------------------------------
        check(c.reuploadScript(), "reuploadScript returned False")
        check(wait_for(lambda: r.getRuntimeState() == 2, 2.0) is not None,
              "the re-uploaded script does not run")
        c.stopScript()
        state = wait_for(lambda: r.getRuntimeState() != 2, 2.0)

        log(f"stopScript: runtime_state {r.getRuntimeState()}, isProgramRunning "
            f"{c.isProgramRunning()}")
        check(state is not None, "stopScript: runtime_state stays PLAYING")
    finally:
        for name, iface in (("control", c), ("io", io), ("receive", r)):
            if iface is not None:
                iface.disconnect()
                log(f"{name} interface disconnected")
    faulthandler.cancel_dump_traceback_later()
    log("OK: ur_rtde 1.6.5 drives palletwin's virtual controller")


if __name__ == "__main__":
    try:
        main()
    except CheckFailed as e:
        log(f"FAIL: {e}")
        sys.exit(1)
    except RuntimeError as e:  # ur_rtde's C++ exceptions
        log(f"FAIL: ur_rtde raised: {e}")
        sys.exit(1)
