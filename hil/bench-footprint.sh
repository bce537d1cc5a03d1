#!/usr/bin/env bash
# hpsd's footprint in the VM beside cyclictest's: resident memory and CPU
# time at 1 kHz, one corner and four, and the cycle's compute time of both.
#
#   hil/bench-footprint.sh --out DIR [--kernel rt|stock] [--short]
#
# One VM boot (hil/vm/run-vm.sh, virtual clock; run it under
# `flock /tmp/hps-vm.lock`), three runs one after the other, each sampled
# over the same window (W s after a 1 s start; W = 6, 2 with --short):
#   cyclictest  cyclictest -m -p 50 -i 1000 -q (the timer floor: what a
#               1 kHz SCHED_FIFO loop costs that does nothing else)
#   one         hpsd with config/hpsd.toml (one corner) at SCHED_FIFO 50, the
#               plant (49) on config/scenarios/paper.toml (speed-hump.toml
#               with --short)
#   four        hpsd with config/hpsd-fullcar.toml (four corners, CAN FD),
#               the full-car plant on double-lane-change.toml (step-steer.toml
#               with --short)
#   locked      the same with lock_memory = true (mlockall: every mapped page
#               resident, the README's PREEMPT_RT setting)
# For each process: VmRSS sampled every 0.5 s (the largest kept), VmHWM
# and the thread count at the end of the window, CPU time over the window
# from /proc/PID/task/*/schedstat (ns, every thread) and /proc/PID/stat
# (utime + stime, clock ticks), guest time from /proc/uptime. Writes
# DIR/footprint.txt (one line per run) and DIR/footprint.json (hil/perf.py
# footprint), with hpsd's closing summaries (compute p50/p99/max, cycles).
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(cd "$here/.." && pwd)
out="" kernel=rt short=0
while [ $# -gt 0 ]; do
    case $1 in
        --out) out=${2:?--out needs a directory}; shift ;;
        --kernel) kernel=${2:?--kernel needs rt or stock}; shift ;;
        --short) short=1 ;;
        -h|--help) sed -n '2,22p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//' >&2; exit 2 ;;
        *) echo "bench-footprint.sh: unknown argument $1" >&2; exit 2 ;;
    esac
    shift
done
[ -n "$out" ] || { echo "bench-footprint.sh: --out DIR is required" >&2; exit 2; }
# shellcheck source=vm/kernel.sh
source "$here/vm/kernel.sh"
hps_kernel_meta "$kernel" bench-footprint.sh > /dev/null || exit 2
command -v cyclictest >/dev/null 2>&1 ||
    { echo "bench-footprint.sh: cyclictest missing; install with: sudo apt-get install rt-tests" >&2; exit 1; }
if [ "$short" -eq 1 ]; then
    window=2 one=speed-hump.toml four=step-steer.toml
else
    window=6 one=paper.toml four=double-lane-change.toml
fi
mkdir -p "$out"
out=$(cd "$out" && pwd)
rm -rf "$out/in" "$out/one" "$out/four" "$out/locked" "$out/bin" "$out/lib" "$out/footprint.txt" "$out/footprint.json"
(cd "$root" && cargo build --release --quiet -p hps -p hps-hil --bins)
bin="$root/target/release"
mkdir -p "$out/in" "$out/one" "$out/four" "$out/locked"
cp -r "$root/config" "$out/in/config"
mkdir -p "$out/in/fullcar"
cp -r "$root/config/." "$out/in/fullcar/"
cp "$root/config/hpsd-fullcar.toml" "$out/in/fullcar/hpsd.toml"
mkdir -p "$out/in/locked"
cp -r "$root/config/." "$out/in/locked/"
{ cat "$root/config/hpsd-fullcar.toml"; printf '\n[cycle]\nlock_memory = true\n'; } > "$out/in/locked/hpsd.toml"
# Into a file, not a pipe: grep -q would close the pipe at its first match.
"$bin/hpsd" --check-config "$out/in/locked/hpsd.toml" > "$out/in/locked/resolved.toml"
grep -q '^lock_memory = true' "$out/in/locked/resolved.toml"
loops=$((window * 1000 + 3000))
cat > "$out/guest.sh" <<GUEST
#!/bin/sh
set -eu
W=$window
# The CPU time of every thread of PID, ns.
cpu_ns() { cat /proc/\$1/task/*/schedstat | awk '{ s += \$1 } END { printf "%d", s }'; }
# utime + stime of PID, clock ticks of USER_HZ = 100 (fields 14 and 15; comm
# has no spaces here).
ticks() { awk '{ print \$14 + \$15 }' /proc/\$1/stat; }
kb() { awk -v k="\$2:" '\$1 == k { print \$2 }' /proc/\$1/status; }
# measure NAME PID: one line into /share/footprint.txt over W s.
measure() {
    sleep 1
    t0=\$(cut -d' ' -f1 /proc/uptime); c0=\$(cpu_ns \$2); s0=\$(ticks \$2)
    rss=0 i=0
    while [ \$i -lt \$((W * 2)) ]; do
        r=\$(kb \$2 VmRSS); [ "\$r" -le "\$rss" ] || rss=\$r
        sleep 0.5; i=\$((i + 1))
    done
    t1=\$(cut -d' ' -f1 /proc/uptime); c1=\$(cpu_ns \$2); s1=\$(ticks \$2)
    r=\$(kb \$2 VmRSS); [ "\$r" -le "\$rss" ] || rss=\$r
    echo "\$1 t0_s=\$t0 t1_s=\$t1 cpu0_ns=\$c0 cpu1_ns=\$c1 ticks0=\$s0 ticks1=\$s1 clk_tck=100 \
rss_max_kb=\$rss hwm_kb=\$(kb \$2 VmHWM) threads=\$(kb \$2 Threads) vmlck_kb=\$(kb \$2 VmLck)" >> /share/footprint.txt
}
cyclictest -m -p 50 -i 1000 -l $loops -q > /share/cyclictest.txt 2>&1 &
ct=\$!
measure cyclictest \$ct
wait \$ct || true
# run NAME CONFIG_DIR SCENARIO: hpsd and the plant, hpsd measured.
run() {
    hpsd --config /share/in/\$2/hpsd.toml --interface vcan0 --rt-priority 50 2> /share/\$1/hpsd.log &
    h=\$!
    sleep 0.3
    kill -0 \$h || { cat /share/\$1/hpsd.log; exit 1; }
    hps-plant --config /share/in/\$2/plant.toml --controller /share/in/\$2/hpsd.toml --interface vcan0 \
        --out /tmp/\$1-plant --rt-priority 49 --lock-memory /share/in/config/scenarios/\$3 2> /share/\$1/plant.log &
    p=\$!
    measure \$1 \$h
    wait \$p
    kill -TERM \$h; wait \$h
}
run one config $one
run four fullcar $four
run locked locked $four
GUEST
# Each run: 1 s + W s measured and the rest of its scenario; generous for TCG.
timeout=$(( (4 * window + 55) * 12 + 240 ))
"$here/vm/deps.sh"
"$here/vm/run-vm.sh" --kernel "$kernel" --share "$out" --timeout "$timeout" --clock virtual \
    --bin "$bin/hpsd" --bin "$bin/hps-plant" --bin "$(command -v cyclictest)"
python3 "$here/perf.py" footprint "$out" --kernel "$kernel"
