#!/bin/sh
# One HIL session on a CAN interface: candump, hpsd and hps-plant for one
# scenario. POSIX sh: it runs on the host and inside the VM's busybox.
#
#   session.sh BIN_DIR CONFIG_DIR SCENARIO OUT_DIR [IFACE] [KILL_PLANT_AT_S]
#
# Writes OUT_DIR/candump.log, hpsd.log, plant.log, plant.csv, plant-metrics.json.
# With KILL_PLANT_AT_S the plant is killed (SIGKILL) that many seconds into the
# run and hpsd is left running for another second, to watch the fail-safe.
# RT_PRIO (environment): run hpsd's cycle at SCHED_FIFO RT_PRIO and the plant
# one below it (a bench on one computer: the controller must win the CPU).
# BASELINE_S (environment): first run hpsd alone (no plant) for that many
# seconds into OUT/baseline.log, the rate this machine gives hpsd by itself.
set -eu
bin=$1 cfg=$2 scenario=$3 out=$4 iface=${5:-vcan0} kill_at=${6:-}
mkdir -p "$out"
hpsd_rt="" plant_rt=""
if [ -n "${RT_PRIO:-}" ]; then
    hpsd_rt="--rt-priority $RT_PRIO"
    plant_rt="--rt-priority $((RT_PRIO - 1)) --lock-memory"
fi
if [ -n "${BASELINE_S:-}" ]; then
    candump -L -r 4194304 "$iface" > /tmp/baseline.log &
    bdump=$!
    # shellcheck disable=SC2086
    "$bin/hpsd" --config "$cfg/hpsd.toml" --interface "$iface" $hpsd_rt 2> "$out/baseline-hpsd.log" &
    bh=$!
    sleep "$BASELINE_S"
    kill -TERM "$bh"; wait "$bh" || true
    sleep 0.2
    kill "$bdump"; wait "$bdump" 2>/dev/null || true
    mv /tmp/baseline.log "$out/baseline.log"
fi
# candump writes to a local file (tmpfs in the VM, where the share is a slow
# 9p mount) and is moved into OUT at the end.
log_dir=$(mktemp -d)
candump -L -r 4194304 "$iface" > "$log_dir/candump.log" &
dump=$!
# shellcheck disable=SC2086
"$bin/hpsd" --config "$cfg/hpsd.toml" --interface "$iface" $hpsd_rt 2> "$out/hpsd.log" &
hpsd=$!
sleep 0.3
if ! kill -0 "$hpsd" 2>/dev/null; then
    echo "session: hpsd exited at start:" >&2
    cat "$out/hpsd.log" >&2
    kill "$dump" 2>/dev/null || true
    mv "$log_dir/candump.log" "$out/candump.log"
    exit 1
fi
plant_rc=0
if [ -n "$kill_at" ]; then
    "$bin/hps-plant" --config "$cfg/plant.toml" --controller "$cfg/hpsd.toml" --interface "$iface" --out "$out" $plant_rt "$scenario" \
        2> "$out/plant.log" &
    plant=$!
    sleep "$kill_at"
    kill -9 "$plant" 2>/dev/null || true
    wait "$plant" 2>/dev/null || true
    sleep 1
else
    "$bin/hps-plant" --config "$cfg/plant.toml" --controller "$cfg/hpsd.toml" --interface "$iface" --out "$out" $plant_rt "$scenario" \
        2> "$out/plant.log" || plant_rc=$?
fi
kill -TERM "$hpsd" 2>/dev/null || true
hpsd_rc=0
wait "$hpsd" || hpsd_rc=$?
sleep 0.2
kill "$dump" 2>/dev/null || true
wait "$dump" 2>/dev/null || true
mv "$log_dir/candump.log" "$out/candump.log"
rmdir "$log_dir"
echo "$hpsd_rc" > "$out/hpsd.rc"
echo "$plant_rc" > "$out/plant.rc"
if [ "$hpsd_rc" -ne 0 ]; then
    echo "session: hpsd exited $hpsd_rc" >&2
    tail -5 "$out/hpsd.log" >&2
    exit 1
fi
if [ "$plant_rc" -ne 0 ]; then
    echo "session: hps-plant exited $plant_rc" >&2
    tail -5 "$out/plant.log" >&2
    exit 1
fi
exit 0
