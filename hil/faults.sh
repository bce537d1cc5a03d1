#!/bin/sh
# The fault-injection session (POSIX sh: runs in the VM's busybox).
#
#   faults.sh BIN_DIR CONFIG_DIR OUT_DIR [IFACE]
#
# hpsd (SCHED_FIFO 50) and hps-plant (49) run config/scenarios/faults.toml
# (flat road, 30 s) on IFACE while faults are injected one after another, each
# case between two marker frames (0x7F0#NN before, 0x7F1#NN after; IDs the
# protocol does not use) so the analysis (hil/faults_report.py) can find its
# window in candump's kernel timestamps:
#   01 bad CRC, 02 repeated counter, 03 counter jump, 04 wrong length
#      (10 frames each from hps-inject, carrying an implausible 0.25 m stroke)
#   05 a flood of unrelated frames for 2 s at the full rate of the configured
#      bus (cangen, one 8-byte frame per frame time at [can] bitrate_bps: 100 %
#      bus load; on vcan, which has no bitrate, `-g 0` would instead flood as
#      fast as the CPU can send), after a 2 s window without it (06 marks it)
#   07 a second sender on the valve-command ID (5 frames)
#   08 vcan0 down for 1 s, then up
#   09 hps-plant killed (SIGKILL), then 0A restarted
set -u
bin=$1 cfg=$2 out=$3 iface=${4:-vcan0}
mkdir -p "$out"
mark() { cansend "$iface" "$1#$2"; }
candump -L -D -r 4194304 "$iface" > /tmp/faults.log 2> "$out/candump.err" &
dump=$!
"$bin/hpsd" --config "$cfg/hpsd.toml" --interface "$iface" --rt-priority 50 2> "$out/hpsd.log" &
hpsd=$!
sleep 0.3
start_plant() {
    "$bin/hps-plant" --config "$cfg/plant.toml" --interface "$iface" --rt-priority 49 \
        --out "$out/$1" "$cfg/scenarios/faults.toml" 2> "$out/$1.log" &
    plant=$!
}
start_plant plant
# The plant's start-up (road, model) takes a while under emulation.
timeout 60 candump -n 20 "$iface,100:7FF" > /dev/null
sleep 1
inject() { # case marker, inject arguments
    mark 7F0 "$1"; shift
    "$bin/hps-inject" --interface "$iface" --rt-priority 60 "$@" >> "$out/inject.log" 2>&1
    sleep 0.2
}
inject 01 bad-crc --count 10; mark 7F1 01
inject 02 repeat-counter --count 10; mark 7F1 02
inject 03 counter-jump --count 10; mark 7F1 03
inject 04 wrong-length --count 10; mark 7F1 04
mark 7F0 06; sleep 2; mark 7F1 06
mark 7F0 05
# Frame time of an 8-byte standard frame without stuffing: 111 bits.
bitrate=$(sed -n 's/^bitrate_bps *= *\([0-9]*\).*/\1/p' "$cfg/hpsd.toml")
gap_ms=$(awk -v b="${bitrate:-500000}" 'BEGIN { printf "%.4f", 111 / b * 1000 }')
echo "flood: cangen -g $gap_ms (ms), the full rate of a ${bitrate:-500000} bit/s bus" > "$out/cangen.err"
timeout 2 cangen "$iface" -g "$gap_ms" -I 555 -L 8 -D r 2>> "$out/cangen.err"
mark 7F1 05
sleep 0.5
inject 07 foreign-command --count 5 --interval-ms 20; sleep 0.3; mark 7F1 07
sleep 0.5
mark 7F0 08
ip link set "$iface" down; sleep 1; ip link set "$iface" up
sleep 1.5
mark 7F1 08
mark 7F0 09
kill -9 "$plant"; wait "$plant" 2>/dev/null
sleep 1
mark 7F1 09
mark 7F0 0A
start_plant plant2
timeout 60 candump -n 200 "$iface,100:7FF" > /dev/null
sleep 1
mark 7F1 0A
kill -TERM "$hpsd"; wait "$hpsd"; echo $? > "$out/hpsd.rc"
kill -9 "$plant" 2>/dev/null; wait "$plant" 2>/dev/null
sleep 0.2
kill "$dump"; wait "$dump" 2>/dev/null
mv /tmp/faults.log "$out/candump.log"
exit 0
