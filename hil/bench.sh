#!/usr/bin/env bash
# Every performance figure of hpsd and the HIL beside its floor, one command.
#
#   hil/bench.sh --out DIR [--short]
#
# Host parts (this machine, no VM):
#   plant     cargo bench -p hps-hil --bench plant, the quarter car (HydroCar)
#             and the full car (FullCar): × real time against the goals
#             (1000×, 250×) and the cost of a 1 ms step, one corner and four
#   sim       hps-sim on config/scenarios/paper.toml --variant hydro-pid, one
#             run after another for T s pinned to CPU 0 (taskset -c 0), then
#             one such loop on each of CPUs 0 and 1: runs per second
#   tune      hps-tune run config/tune/lqg-quick.toml (4 candidates × 2
#             cases) for T s, taskset -c 0 with RAYON_NUM_THREADS=1, then
#             taskset -c 0,1 with RAYON_NUM_THREADS=2: runs per second
# VM parts (each boot under `flock /tmp/hps-vm.lock`, virtual clock):
#   vm-rt, vm-stock  hil/bench-vm.sh --kernel rt|stock: wake-up lateness
#             against cyclictest's, reaction time against a bare C
#             reflector's, sample age at trigger = "sensor"
#   footprint hil/bench-footprint.sh --kernel rt: hpsd's resident memory and
#             CPU beside cyclictest's, one corner and four, and the cycle's
#             compute time of both
# Writes DIR/perf.json (hil/perf.py assemble: every figure with its value,
# unit, floor, ratio, goal and whether it is met; the machine; the commands)
# and checks it is complete (hil/perf.py check). Without --short a run takes
# about 7 minutes plus the wait for the VM lock; T = 20 s.
# --short (CI): T = 3 s, the plant bench in the release profile, the VM
# boots on config/scenarios/speed-hump.toml (6 s) and the footprint's short
# window; a few minutes. Its figures are
# not judged (timing on a shared machine is noise), only the file's
# completeness.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(cd "$here/.." && pwd)
out="" short=0
while [ $# -gt 0 ]; do
    case $1 in
        --out) out=${2:?--out needs a directory}; shift ;;
        --short) short=1 ;;
        -h|--help) sed -n '2,30p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//' >&2; exit 2 ;;
        *) echo "bench.sh: unknown argument $1" >&2; exit 2 ;;
    esac
    shift
done
[ -n "$out" ] || { echo "bench.sh: --out DIR is required" >&2; exit 2; }
command -v taskset >/dev/null 2>&1 || { echo "bench.sh: taskset missing (util-linux)" >&2; exit 1; }
[ "$(nproc)" -ge 2 ] || { echo "bench.sh: the 2-core figures need 2 CPUs; this machine has $(nproc)" >&2; exit 1; }
mkdir -p "$out"
out=$(cd "$out" && pwd)
rm -rf "$out/host" "$out/perf.json" "$out/commands.txt" "$out/machine.json"
mkdir -p "$out/host"
if [ "$short" -eq 1 ]; then
    secs=3 vm_args=("$root/config/scenarios/speed-hump.toml") fp_args=(--short)
else
    secs=20 vm_args=() fp_args=()
fi
cd "$root"
# Every command that makes a figure, as run (with DIR for the output).
note() { printf '%s\n' "$*" >> "$out/commands.txt"; }
python3 "$here/perf.py" machine --short "$short" > "$out/machine.json"

echo "bench.sh: building"
cargo build --release --quiet -p hps -p hps-hil --bins
bin="$root/target/release"

echo "bench.sh: plant"
# --short takes the release profile, which the tests have built, instead
# of the bench profile's whole-program build (minutes in a fresh clone, for
# figures --short does not judge).
bench_profile=()
[ "$short" -eq 0 ] || bench_profile=(--profile release)
for p in HydroCar FullCar; do
    note "HPS_BENCH='$p\$' cargo bench -p hps-hil --bench plant ${bench_profile[*]}"
    HPS_BENCH="$p\$" cargo bench --quiet -p hps-hil --bench plant "${bench_profile[@]}" \
        > "$out/host/plant-$p.txt" 2> "$out/host/plant-$p.err"
done

# loop_runs SECONDS CPUS CMD...: CMD run again and again on CPUS for
# SECONDS (the last run finishes); prints "runs elapsed_s".
loop_runs() {
    local s=$1 cpus=$2 n=0 t0 t1
    shift 2
    t0=$(date +%s.%N)
    while :; do
        taskset -c "$cpus" "$@" > /dev/null 2>&1
        n=$((n + 1))
        t1=$(date +%s.%N)
        awk -v a="$t0" -v b="$t1" -v s="$s" 'BEGIN { exit !(b - a >= s) }' && break
    done
    awk -v n="$n" -v a="$t0" -v b="$t1" 'BEGIN { printf "%d %.3f\n", n, b - a }'
}

echo "bench.sh: hps-sim runs per second, 1 and 2 cores (${secs} s each)"
sim=("$bin/hps-sim" config/scenarios/paper.toml --variant hydro-pid)
note "taskset -c 0 ${sim[*]} --out DIR/host/sim-0   (again and again for $secs s)"
note "taskset -c 0 ... & taskset -c 1 ${sim[*]} --out DIR/host/sim-1   (one loop per CPU, $secs s)"
cut -d' ' -f1-3 /proc/loadavg > "$out/host/sim.load"
loop_runs "$secs" 0 "${sim[@]}" --out "$out/host/sim-0" > "$out/host/sim-1core.txt"
loop_runs "$secs" 0 "${sim[@]}" --out "$out/host/sim-0" > "$out/host/sim-2core-0.txt" &
pid0=$!
loop_runs "$secs" 1 "${sim[@]}" --out "$out/host/sim-1" > "$out/host/sim-2core-1.txt"
wait "$pid0"

echo "bench.sh: hps-tune runs per second, 1 and 2 cores (${secs} s each)"
tune=("$bin/hps-tune" run config/tune/lqg-quick.toml)
note "RAYON_NUM_THREADS=1 taskset -c 0 ${tune[*]} --out DIR/host/tune   (again and again for $secs s)"
note "RAYON_NUM_THREADS=2 taskset -c 0,1 ${tune[*]} --out DIR/host/tune   (again and again for $secs s)"
cut -d' ' -f1-3 /proc/loadavg > "$out/host/tune.load"
RAYON_NUM_THREADS=1 loop_runs "$secs" 0 "${tune[@]}" --out "$out/host/tune" > "$out/host/tune-1core.txt"
RAYON_NUM_THREADS=2 loop_runs "$secs" 0,1 "${tune[@]}" --out "$out/host/tune" > "$out/host/tune-2core.txt"
# A run that failed would count as a fast one: the last one must have written its result.
[ -s "$out/host/tune/candidates.csv" ] || { echo "bench.sh: hps-tune wrote no candidates.csv" >&2; exit 1; }
[ -s "$out/host/sim-0/report.json" ] && [ -s "$out/host/sim-1/report.json" ] ||
    { echo "bench.sh: hps-sim wrote no report.json" >&2; exit 1; }

for k in rt stock; do
    echo "bench.sh: VM, $k kernel: hil/bench-vm.sh (waiting for /tmp/hps-vm.lock)"
    note "flock /tmp/hps-vm.lock hil/bench-vm.sh --kernel $k --out DIR/vm-$k ${vm_args[*]#"$root/"}"
    flock /tmp/hps-vm.lock "$here/bench-vm.sh" --kernel "$k" --out "$out/vm-$k" "${vm_args[@]}" > "$out/vm-$k.log" 2>&1 ||
        { tail -20 "$out/vm-$k.log" >&2; echo "bench.sh: bench-vm.sh --kernel $k failed (log: $out/vm-$k.log)" >&2; exit 1; }
done
echo "bench.sh: VM, footprint (waiting for /tmp/hps-vm.lock)"
note "flock /tmp/hps-vm.lock hil/bench-footprint.sh --kernel rt --out DIR/footprint ${fp_args[*]}"
flock /tmp/hps-vm.lock "$here/bench-footprint.sh" --kernel rt --out "$out/footprint" "${fp_args[@]}" > "$out/footprint.log" 2>&1 ||
    { tail -20 "$out/footprint.log" >&2; echo "bench.sh: bench-footprint.sh failed (log: $out/footprint.log)" >&2; exit 1; }

python3 "$here/perf.py" assemble "$out"
python3 "$here/perf.py" check "$out/perf.json"
python3 "$here/perf.py" render "$out/perf.json"
