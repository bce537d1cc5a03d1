#!/bin/sh
# The fault-injection session (POSIX sh: runs in the VM's busybox).
#
#   faults.sh BIN_DIR CONFIG_DIR OUT_DIR [IFACE] [CAR]
#
# CAR quarter (default): the quarter car's session below. CAR full: the full
# car's (CONFIG_DIR/hpsd.toml the four-corner core on CAN FD), on
# config/scenarios/faults-fullcar.toml (a 0.3 g lateral hold, then straight):
#   the plant itself clears the rear-right corner's valid bits in FdSensors
#      for 0.1 s from 0.8 s, leaves VehicleDynamics out for 0.2 s from 1.3 s
#      and sends it implausible (a_y 20 m/s^2) for 0.2 s from 2.0 s (hps-plant
#      --corner-invalid, --vehicle-lost, --vehicle-implausible: simulated
#      time; the analysis finds the windows in the log)
#   11 bad CRC on the FD sensor frame, 12 a classic frame on the FD sensor
#      frame's ID (10 each from hps-inject, SIGUSR1 snapshots around each)
#   then the plant runs to its end and must exit 0.
#
# hpsd (SCHED_FIFO 50) and hps-plant (49) run config/scenarios/faults.toml
# (flat road, 30 s) on IFACE while faults are injected one after another, each
# case between two marker frames (0x7F0#NN before, 0x7F1#NN after; IDs the
# protocol does not use) so the analysis (hil/faults_report.py) can find its
# window in candump's kernel timestamps:
#   01 bad CRC, 02 repeated counter, 03 counter jump, 04 wrong length
#      (10 frames each from hps-inject, carrying an implausible 0.25 m stroke)
#   05 a flood of unrelated frames for 2 s at the full frame rate of the
#      configured bus (hps-inject flood: one 8-byte frame per 111-bit frame
#      time at [can] bitrate_bps, on absolute deadlines: 100 % bus load), after
#      a 2 s window without it (06 marks it)
#   07 a second sender on the valve-command ID (5 frames)
#   08 vcan0 down for 1 s, then up
#   09 hps-plant killed (SIGKILL), then 0A restarted (and stopped with
#      SIGTERM at the end: it must exit 0)
# Around each case hpsd is sent SIGUSR1 and logs its counters since the start
# (a `counters` line); OUT_DIR/snapshots.txt names them in order ("NN before",
# "NN after"), so the analysis takes each case's rejections from hpsd's own
# counters. Every injection and link command must succeed: the first that
# fails is written to OUT_DIR/injection-failed and ends the session (exit 1)
# after the logs are saved.
set -u
bin=$1 cfg=$2 out=$3 iface=${4:-vcan0} car=${5:-quarter}
mkdir -p "$out"
: > "$out/snapshots.txt"
: > "$out/injections.txt"
mark() { cansend "$iface" "$1#$2"; }
candump -L -D -r 4194304 "$iface" > /tmp/faults.log 2> "$out/candump.err" &
dump=$!
"$bin/hpsd" --config "$cfg/hpsd.toml" --interface "$iface" --rt-priority 50 2> "$out/hpsd.log" &
hpsd=$!
plant=""
sleep 0.3
finish() { # exit code
    [ -z "$plant" ] || kill -9 "$plant" 2>/dev/null
    kill -TERM "$hpsd" 2>/dev/null; wait "$hpsd"; echo $? > "$out/hpsd.rc"
    sleep 0.2
    kill "$dump"; wait "$dump" 2>/dev/null
    mv /tmp/faults.log "$out/candump.log"
    exit "$1"
}
# Run a command of the injection; on failure, record it and end the session.
must() {
    if "$@" >> "$out/inject.log" 2>&1; then
        echo "ok $*" >> "$out/injections.txt"
    else
        rc=$?
        echo "exit $rc: $*" | tee -a "$out/injections.txt" > "$out/injection-failed"
        echo "faults.sh: injection failed (exit $rc): $*" >&2
        finish 1
    fi
}
snap() { # case, before|after
    kill -USR1 "$hpsd"
    echo "$1 $2" >> "$out/snapshots.txt"
    sleep 0.05
}
start_plant() { # name, scenario, extra hps-plant arguments
    name=$1 scen=$2; shift 2
    "$bin/hps-plant" --config "$cfg/plant.toml" --controller "$cfg/hpsd.toml" --interface "$iface" --rt-priority 49 --lock-memory \
        --out "$out/$name" "$@" "$cfg/scenarios/$scen" 2> "$out/$name.log" &
    plant=$!
}
inject() { # case marker, inject arguments
    mark 7F0 "$1"; snap "$1" before
    case=$1; shift
    must "$bin/hps-inject" --interface "$iface" --rt-priority 60 "$@"
    sleep 0.2
    snap "$case" after; mark 7F1 "$case"
}
if [ "$car" = full ]; then
    echo "full car: hps-plant --corner-invalid 3:0.8:0.1 --vehicle-lost 1.3:0.2 --vehicle-implausible 2.0:0.2" >> "$out/injections.txt"
    start_plant plant faults-fullcar.toml --corner-invalid 3:0.8:0.1 --vehicle-lost 1.3:0.2 --vehicle-implausible 2.0:0.2
    must timeout 60 candump -n 20 "$iface,110:7FF"
    # Past the plant's own faults (and the feed-forward's return) first.
    sleep 3
    inject 11 fd-bad-crc --count 10
    inject 12 classic-on-fd --count 10
    wait "$plant"; echo $? > "$out/plant.rc"
    plant=""
    finish 0
fi
start_plant plant faults.toml
# The plant's start-up (road, model) takes a while under emulation.
must timeout 60 candump -n 20 "$iface,100:7FF"
sleep 1
inject 01 bad-crc --count 10
inject 02 repeat-counter --count 10
inject 03 counter-jump --count 10
inject 04 wrong-length --count 10
mark 7F0 06; sleep 2; mark 7F1 06
# The configured bus's bitrate (the flood fills it).
bitrate=$(sed -n 's/^bitrate_bps *= *\([0-9]*\).*/\1/p' "$cfg/hpsd.toml")
echo "flood: hps-inject flood --bitrate-bps ${bitrate:-500000} --seconds 2" >> "$out/injections.txt"
mark 7F0 05
must "$bin/hps-inject" --interface "$iface" flood --bitrate-bps "${bitrate:-500000}" --seconds 2
mark 7F1 05
sleep 0.5
mark 7F0 07
must "$bin/hps-inject" --interface "$iface" --rt-priority 60 foreign-command --count 5 --interval-ms 20
sleep 0.3; mark 7F1 07
sleep 0.5
mark 7F0 08
must ip link set "$iface" down; sleep 1; must ip link set "$iface" up
sleep 1.5
mark 7F1 08
mark 7F0 09
kill -9 "$plant"; wait "$plant" 2>/dev/null
sleep 1
mark 7F1 09
mark 7F0 0A
start_plant plant2 faults.toml
must timeout 60 candump -n 200 "$iface,100:7FF"
sleep 1
mark 7F1 0A
kill -TERM "$plant"; wait "$plant"; echo $? > "$out/plant2.rc"
plant=""
finish 0
