#!/usr/bin/env bash
# hpsd's timing in the VM against the floors of the same boot: its cycle's
# wake-up lateness against cyclictest's, its reaction time against a bare C
# reflector's.
#
#   hil/bench-vm.sh --out DIR [--kernel rt|stock] [--vm-clock virtual|host]
#                   [--bins DIR] [SCENARIO]
#
# --bins DIR takes hpsd, hps-plant and hps-sim from DIR instead of building
# them (a copy of another build, to set two builds side by side).
# One VM boot (hil/vm/run-vm.sh; run it under `flock /tmp/hps-vm.lock`),
# first the cost of the system calls on the receive-and-answer path
# (hil/bench/syscalls.c, in the guest on vcan0 and on the host without CAN),
# then the timer floor and hpsd alone, as long as SCENARIO lasts:
#   cyclictest cyclictest -m -p 50 -i 1000 -l N -q -N -h 100000 (rt-tests,
#              from the host's package with its libraries, via run-vm.sh
#              --bin): a histogram of 1 ns buckets up to 100 us
#   baseline   hpsd alone at SCHED_FIFO 50, trigger = "deadline", 1 kHz (the
#              deadline session's BASELINE_S): its wake-up lateness
# then the plant on SCENARIO (default config/scenarios/paper.toml) three times:
#   reflector  hil/bench/reflector.c (gcc on the host, against the libc the
#              guest image ships): blocking read of the corner-0 sensor
#              frame, write of it back as 0x7F0; SCHED_FIFO 50, the plant 49
#   deadline   hpsd with config/hpsd.toml (trigger = "deadline"), as hil/run.sh
#   sensor     hpsd with trigger = "sensor"
# and writes DIR/perf-vm.json (hil/bench_vm.py): wake-up lateness p50/p99/max
# of cyclictest and of hpsd alone with their ratios; sensor frame to answer
# on the bus, p50/p99/max, for each of the three, the ratios to the
# reflector's p99; hpsd's closing summaries (sample age, wake-up
# lateness, compute, overruns); and the system calls' costs.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(cd "$here/.." && pwd)
out="" bins="" kernel=rt vm_clock=${HPS_VM_CLOCK:-virtual} scenario="$root/config/scenarios/paper.toml"
while [ $# -gt 0 ]; do
    case $1 in
        --out) out=${2:?--out needs a directory}; shift ;;
        --bins) bins=${2:?--bins needs a directory}; shift ;;
        --kernel) kernel=${2:?--kernel needs rt or stock}; shift ;;
        --vm-clock) vm_clock=${2:?--vm-clock needs virtual or host}; shift ;;
        -h|--help) sed -n '2,34p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//' >&2; exit 2 ;;
        -*) echo "bench-vm.sh: unknown option $1" >&2; exit 2 ;;
        *) scenario=$1 ;;
    esac
    shift
done
[ -n "$out" ] || { echo "bench-vm.sh: --out DIR is required" >&2; exit 2; }
# shellcheck source=vm/kernel.sh
source "$here/vm/kernel.sh"
hps_kernel_meta "$kernel" bench-vm.sh > /dev/null || exit 2
[ -f "$scenario" ] || { echo "bench-vm.sh: scenario $scenario not found" >&2; exit 2; }
case $scenario in
    "$root/config/"*) ;;
    *) echo "bench-vm.sh: the scenario must lie under config/ (it is staged with it)" >&2; exit 2 ;;
esac
if ! command -v cyclictest >/dev/null 2>&1; then
    if [ "$(id -u)" -eq 0 ]; then
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq rt-tests >/dev/null
    else
        echo "bench-vm.sh: cyclictest missing; install with: sudo apt-get install rt-tests" >&2; exit 1
    fi
fi
if ! command -v gcc >/dev/null 2>&1; then
    if [ "$(id -u)" -eq 0 ]; then
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq gcc libc6-dev >/dev/null
    else
        echo "bench-vm.sh: gcc missing; install with: sudo apt-get install gcc libc6-dev" >&2; exit 1
    fi
fi
mkdir -p "$out"
out=$(cd "$out" && pwd)
rm -rf "$out/in" "$out/reflector" "$out/deadline" "$out/sensor" "$out/bin" "$out/lib" "$out/perf-vm.json" \
    "$out/cyclictest.txt" "$out/syscalls.txt" "$out/syscalls-host.txt"
if [ -n "$bins" ]; then
    bin=$(cd "$bins" && pwd)
    for b in hpsd hps-plant hps-sim; do
        [ -x "$bin/$b" ] || { echo "bench-vm.sh: --bins $bins has no $b" >&2; exit 2; }
    done
else
    (cd "$root" && cargo build --release --quiet -p hps -p hps-hil --bins)
    bin="$root/target/release"
fi
duration=$("$bin/hps-sim" --print-duration "$scenario")
loops=$(awk -v d="$duration" 'BEGIN { printf "%d", d * 1000 }')
seconds=$(awk -v d="$duration" 'BEGIN { printf "%d", d + 0.999 }')
mkdir -p "$out/in" "$out/reflector"
gcc -O2 -Wall -Wextra -Werror -o "$out/in/hps-reflector" "$here/bench/reflector.c"
gcc -O2 -Wall -Wextra -Werror -o "$out/in/hps-syscalls" "$here/bench/syscalls.c"
"$out/in/hps-syscalls" > "$out/syscalls-host.txt" 2> /dev/null || true
cp -r "$root/config" "$out/in/config"
cp -r "$root/config" "$out/in/sensor-config"
sed -i 's/^trigger = "deadline" /trigger = "sensor"   /' "$out/in/sensor-config/hpsd.toml"
grep -q '^trigger = "sensor" ' "$out/in/sensor-config/hpsd.toml"
cp "$here/session.sh" "$out/in/"
guest_scenario=${scenario#"$root/config/"}
cat > "$out/guest.sh" <<GUEST
#!/bin/sh
set -eu
s=$guest_scenario
# The system calls of the receive-and-answer path, on vcan0.
hps-syscalls vcan0 > /share/syscalls.txt 2> /share/syscalls.err || true
# The timer floor: cyclictest as long as the scenario, 1 kHz, SCHED_FIFO 50.
cyclictest -m -p 50 -i 1000 -l $loops -q -N -h 100000 > /tmp/cyclictest.txt 2> /share/cyclictest.err || true
mv /tmp/cyclictest.txt /share/cyclictest.txt
# The reflector: the plant's sensor frames echoed, no hpsd.
candump -L -r 4194304 vcan0 > /tmp/reflector.log &
dump=\$!
hps-reflector vcan0 100 7f0 50 2> /share/reflector/reflector.log &
refl=\$!
sleep 0.3
hps-plant --config /share/in/config/plant.toml --controller /share/in/config/hpsd.toml --interface vcan0 \
    --out /tmp/reflector-plant --rt-priority 49 --lock-memory /share/in/config/\$s 2> /share/reflector/plant.log || true
kill \$refl; wait \$refl 2>/dev/null || true
sleep 0.2
kill \$dump; wait \$dump 2>/dev/null || true
mv /tmp/reflector.log /share/reflector/candump.log
BASELINE_S=$seconds RT_PRIO=50 sh /share/in/session.sh /share/bin /share/in/config /share/in/config/\$s /share/deadline vcan0
RT_PRIO=50 sh /share/in/session.sh /share/bin /share/in/sensor-config /share/in/config/\$s /share/sensor vcan0
GUEST
timeout=$(awk -v d="$duration" 'BEGIN { printf "%d", 5 * d * 12 + 240 }')
"$here/vm/deps.sh"
"$here/vm/run-vm.sh" --kernel "$kernel" --share "$out" --timeout "$timeout" --clock "$vm_clock" \
    --bin "$bin/hpsd" --bin "$bin/hps-plant" --bin "$out/in/hps-reflector" --bin "$out/in/hps-syscalls" --bin "$(command -v cyclictest)"
python3 "$here/bench_vm.py" "$out" --kernel "$kernel" --clock "$vm_clock"
