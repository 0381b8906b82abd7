#!/usr/bin/env bash
# Prove that the real ur_rtde client (PyPI ur-rtde==1.6.5) drives `palletwin serve`: start the
# virtual controller on its default ports (ur_rtde hard-codes 30004), run
# scripts/ur_rtde_check.py against it, shut it down from the dashboard and check its report.
#
# Environment:
#   PALLETWIN_UR_RTDE_VENV  venv holding ur_rtde (default ~/.cache/palletwin/ur-rtde-venv;
#                           created, and ur-rtde installed, only when `import rtde_receive` fails)
#   CARGO_TARGET_DIR        where palletwin is built (default ~/.cache/palletwin/target)
#   PYTHON                  interpreter for the venv (default python3; ur-rtde 1.6.5 has wheels
#                           for CPython 3.11)
#   UR_RTDE_CHECK_TIMEOUT   seconds the Python check may take (default 120)
set -euo pipefail
cd "$(dirname "$0")/.."

venv="${PALLETWIN_UR_RTDE_VENV:-$HOME/.cache/palletwin/ur-rtde-venv}"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/palletwin/target}"
check_timeout="${UR_RTDE_CHECK_TIMEOUT:-120}"
started=$(date +%s.%N)

# Ports the virtual controller uses with its defaults (UR's layout).
rtde_port=30004
dashboard_port=29999

workdir=$(mktemp -d "${TMPDIR:-/tmp}/ur_rtde_check.XXXXXX")
report="$workdir/report.json"
server_log="$workdir/serve.stderr"
server_pid=""

port_open() {
    # A connect through bash's /dev/tcp, in a subshell so the descriptor closes at once.
    (exec 3<>"/dev/tcp/127.0.0.1/$1") 2>/dev/null
}

cleanup() {
    local rc=$?
    trap - EXIT INT TERM
    if [[ -n "$server_pid" ]] && kill -0 "$server_pid" 2>/dev/null; then
        echo "ur_rtde_check: killing palletwin serve (pid $server_pid)" >&2
        kill "$server_pid" 2>/dev/null || true
        for _ in $(seq 50); do
            kill -0 "$server_pid" 2>/dev/null || break
            sleep 0.1
        done
        kill -9 "$server_pid" 2>/dev/null || true
    fi
    if [[ -s "$server_log" ]]; then
        echo "---- palletwin serve stderr ----"
        cat "$server_log"
        echo "--------------------------------"
    fi
    rm -rf "$workdir"
    if [[ $rc -ne 0 ]]; then
        echo "ur_rtde_check: FAILED (exit $rc)" >&2
    fi
    exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

echo "== ur_rtde venv: $venv"
if ! "$venv/bin/python" -c 'import rtde_receive, rtde_io, rtde_control' 2>/dev/null; then
    "${PYTHON:-python3}" -m venv "$venv"
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check ur-rtde==1.6.5
    "$venv/bin/python" -c 'import rtde_receive, rtde_io, rtde_control'
fi
"$venv/bin/python" -c 'import sys, importlib.metadata as m; print("ur_rtde", m.version("ur_rtde"), "on Python", sys.version.split()[0])'

echo "== building palletwin"
# The binary the tests build: a plain `cargo build` resolves other dependency features than
# `cargo test --workspace` and, on a cold target dir, compiles the Rerun SDK a second time.
cargo test --workspace --locked --no-run --quiet
palletwin="$CARGO_TARGET_DIR/debug/palletwin"
[[ -x "$palletwin" ]] || { echo "ur_rtde_check: no binary at $palletwin" >&2; exit 1; }

# Start `palletwin serve` with the arguments given, its report to $report; return once its RTDE
# port accepts.
serve() {
    for p in "$rtde_port" "$dashboard_port" 30002 30003; do
        if port_open "$p"; then
            echo "ur_rtde_check: port $p is already in use (another controller running?)" >&2
            exit 1
        fi
    done
    rm -f "$report"
    echo "== palletwin serve $* --report $report"
    "$palletwin" serve "$@" --report "$report" 2>"$server_log" &
    server_pid=$!
    local waited=0
    until port_open "$rtde_port"; do
        if ! kill -0 "$server_pid" 2>/dev/null; then
            wait "$server_pid" || true
            echo "ur_rtde_check: palletwin serve exited before listening on $rtde_port" >&2
            exit 1
        fi
        if (( waited >= 300 )); then
            echo "ur_rtde_check: port $rtde_port not accepting after 30 s" >&2
            exit 1
        fi
        sleep 0.1
        waited=$((waited + 1))
    done
    echo "RTDE port $rtde_port accepts after $(awk "BEGIN{print $waited / 10}") s"
}

# Stop the server from the dashboard, as an integrator would; check it exits 0 and reports.
shutdown_server() {
    echo "== dashboard shutdown"
    exec 3<>"/dev/tcp/127.0.0.1/$dashboard_port"
    local banner answer
    banner=$(timeout 5 head -1 <&3)
    echo "dashboard: $banner"
    echo shutdown >&3
    answer=$(timeout 5 head -1 <&3)
    exec 3<&-
    echo "dashboard: $answer"
    [[ "$answer" == "Shutting down" ]] || { echo "ur_rtde_check: unexpected shutdown reply" >&2; exit 1; }
    for _ in $(seq 100); do
        kill -0 "$server_pid" 2>/dev/null || break
        sleep 0.1
    done
    if kill -0 "$server_pid" 2>/dev/null; then
        echo "ur_rtde_check: palletwin serve still running 10 s after shutdown" >&2
        exit 1
    fi
    local server_rc=0
    wait "$server_pid" || server_rc=$?
    server_pid=""
    [[ $server_rc -eq 0 ]] || { echo "ur_rtde_check: palletwin serve exited with $server_rc" >&2; exit 1; }
    [[ -s "$report" ]] || { echo "ur_rtde_check: no report at $report" >&2; exit 1; }
    "$venv/bin/python" - "$report" <<'EOF'
import json, sys
r = json.load(open(sys.argv[1]))
for key in ("scenario", "sim_time_s", "cycles", "overruns", "boxes"):
    if key not in r:
        sys.exit(f"ur_rtde_check: report lacks {key!r}")
print(f"report: scenario {r['scenario']}, {r['sim_time_s']:.1f} s simulated in {r['cycles']} "
      f"cycles, {r['overruns']} overruns, longest step {1e3 * r['max_step_s']:.2f} ms, "
      f"{len(r['events'])} events, {len(r['boxes'])} boxes")
EOF
}

# The checks dump their stacks a little before `timeout` kills them, so a hang shows where.
py_timeout=$(( check_timeout > 10 ? check_timeout - 5 : check_timeout ))

serve
echo "== ur_rtde check (timeout ${check_timeout} s)"
check_started=$(date +%s.%N)
timeout --kill-after=5 "$check_timeout" \
    "$venv/bin/python" -u scripts/ur_rtde_check.py --timeout "$py_timeout"
check_s=$(awk "BEGIN{printf \"%.1f\", $(date +%s.%N) - $check_started}")
shutdown_server

# forceMode against the peg with a held box, in the cell made for it.
serve scenarios/ur-rtde-peg.toml
echo "== ur_rtde force-mode check against the peg (timeout ${check_timeout} s)"
timeout --kill-after=5 "$check_timeout" \
    "$venv/bin/python" -u scripts/ur_rtde_peg_check.py --palletwin "$palletwin" --timeout "$py_timeout"
shutdown_server
# The twin's ground truth: the box was gripped and released and stands on the pallet again,
# with no protective stop on the way.
"$venv/bin/python" - "$report" <<'EOF'
import json, sys
r = json.load(open(sys.argv[1]))
kinds = [e["kind"] for e in r["events"]]
if "protective_stop" in kinds:
    sys.exit(f"ur_rtde_check: a protective stop in the peg check: {r['events']}")
if "grasp" not in kinds or "detach" not in kinds:
    sys.exit(f"ur_rtde_check: the peg check's box was not gripped and released: {kinds}")
(box,) = r["boxes"]
if abs(box["position"][2] - 0.244) > 0.005:
    sys.exit(f"ur_rtde_check: the peg check's box ended at z {box['position'][2]:.4f} m, not on the pallet")
print(f"peg check: the box was gripped, pushed, released; it stands at "
      f"{[round(v, 4) for v in box['position']]} m")
EOF
echo "ur_rtde_check: OK (check ${check_s} s, total $(awk "BEGIN{printf \"%.1f\", $(date +%s.%N) - $started}") s)"
