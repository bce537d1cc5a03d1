#!/usr/bin/env bash
# HIL run: hpsd and hps-plant close the loop over SocketCAN on vcan0.
#
#   hil/run.sh [--vm|--host] [--kill-plant-at S] SCENARIO --out DIR
#   hil/run.sh [--vm|--host] --faults [--car full] --out DIR
#
# --host   use this machine's vcan0 (created when root and the kernel has vcan)
# --vm     boot a QEMU VM with Debian's kernel, where vcan exists (hil/vm/)
# neither  the host when it can, else the VM
# --kill-plant-at S   SIGKILL hps-plant S seconds into the run (fail-safe test)
# --controller FILE   hpsd's configuration for the run instead of
#                     config/hpsd.toml, or config/hpsd-fullcar.toml for a
#                     full-car scenario (car = "full": the four-corner core
#                     on CAN FD); staged as DIR/in/config/hpsd.toml; the
#                     plant's metrics use its stroke setpoint too
# --rt-priority N     run hpsd's cycle at SCHED_FIFO N and the plant at N-1
#                     (default 50 in the VM, a dedicated bench; off on the host)
# --baseline S        first run hpsd alone for S seconds (DIR/baseline.log): the
#                     rate this machine gives it without the plant
# --faults            the fault-injection suite (hil/faults.sh) on a flat road:
#                     writes DIR/faults.json, one entry per case
# --car full          with --faults: the full car's session instead (the
#                     four-corner core on CAN FD, faults-fullcar.toml)
# --kernel K          the VM's Debian kernel: rt (default; linux-image-rt-amd64,
#                     PREEMPT_RT, what a car's computer runs) or stock
#                     (linux-image-amd64, whose occasional ~0.5 ms kernel
#                     stalls can slip hpsd past the plant's next step)
# --vm-clock C        the VM's time base (hil/vm/run-vm.sh --clock): virtual
#                     (default: instruction-counted, deterministic, 1 vCPU) or
#                     host (wall clock, 2 vCPUs, timing varies with the host)
#
# Writes DIR/candump.log (candump -L), DIR/report.json (plant metrics, frame
# counts and rates per message, fail-safe timing), the figures (hps-report:
# the plant's ground truth and the bus timing, as SVG) and prints a summary.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(cd "$here/.." && pwd)

usage() {
    sed -n '2,33p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//' >&2
    exit 2
}

mode=auto kill_at="" scenario="" out="" rt_prio="" baseline="" faults=0 controller="" fault_car=quarter
vm_clock=${HPS_VM_CLOCK:-virtual}
kernel=rt
while [ $# -gt 0 ]; do
    case $1 in
        --vm) mode=vm ;;
        --host) mode=host ;;
        --kill-plant-at) kill_at=${2:?--kill-plant-at needs seconds}; shift ;;
        --controller) controller=${2:?--controller needs a file}; shift ;;
        --rt-priority) rt_prio=${2:?--rt-priority needs 2..99}; shift ;;
        --baseline) baseline=${2:?--baseline needs seconds}; shift ;;
        --faults) faults=1 ;;
        --car) fault_car=${2:?--car needs quarter or full}; shift ;;
        --vm-clock) vm_clock=${2:?--vm-clock needs virtual or host}; shift ;;
        --kernel) kernel=${2:?--kernel needs rt or stock}; shift ;;
        --out) out=${2:?--out needs a directory}; shift ;;
        -h|--help) usage ;;
        -*) echo "hil/run.sh: unknown option $1" >&2; usage ;;
        *) [ -z "$scenario" ] || { echo "hil/run.sh: one scenario only" >&2; usage; }
           scenario=$1 ;;
    esac
    shift
done
# shellcheck source=vm/kernel.sh
source "$here/vm/kernel.sh"
hps_kernel_meta "$kernel" hil/run.sh > /dev/null || exit 2
if [ "$faults" -eq 1 ]; then
    [ -z "$scenario" ] || { echo "hil/run.sh: --faults takes no SCENARIO" >&2; usage; }
    case $fault_car in
        quarter) scenario="$root/config/scenarios/faults.toml" ;;
        full) scenario="$root/config/scenarios/faults-fullcar.toml" ;;
        *) echo "hil/run.sh: --car $fault_car: use quarter or full" >&2; exit 2 ;;
    esac
elif [ "$fault_car" != quarter ]; then
    echo "hil/run.sh: --car goes with --faults (a scenario says its car itself)" >&2; exit 2
fi
[ -n "$scenario" ] || { echo "hil/run.sh: no SCENARIO given" >&2; usage; }
[ -f "$scenario" ] || { echo "hil/run.sh: scenario file $scenario not found" >&2; exit 2; }
[ -n "$out" ] || out="$root/out/$(basename "$scenario" .toml)"
[ -z "$controller" ] || [ -f "$controller" ] || { echo "hil/run.sh: controller config $controller not found" >&2; exit 2; }
mkdir -p "$out"
out=$(cd "$out" && pwd)
scenario=$(cd "$(dirname "$scenario")" && pwd)/$(basename "$scenario")

host_has_vcan() {
    if ip link show vcan0 >/dev/null 2>&1; then return 0; fi
    [ "$(id -u)" -eq 0 ] || return 1
    command -v ip >/dev/null 2>&1 || return 1
    modprobe vcan 2>/dev/null || true
    ip link add dev vcan0 type vcan 2>/dev/null || return 1
    # MTU 72 (CAN FD frames too) while it is still down.
    ip link set dev vcan0 mtu 72 || echo "hil/run.sh: warning: vcan0 mtu 72 failed (classic frames only)" >&2
}

if [ "$mode" = auto ]; then
    if host_has_vcan; then mode=host; else mode=vm; fi
    echo "hil/run.sh: using the $mode"
fi

need_tools() {
    local missing=()
    for t in "$@"; do command -v "$t" >/dev/null 2>&1 || missing+=("$t"); done
    [ ${#missing[@]} -eq 0 ] && return 0
    if [ "$(id -u)" -eq 0 ]; then
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq can-utils iproute2 >/dev/null
    else
        echo "hil/run.sh: missing ${missing[*]}; install with: sudo apt-get install can-utils iproute2" >&2
        exit 1
    fi
}

echo "hil/run.sh: building release binaries"
(cd "$root" && cargo build --release --quiet -p hps -p hps-hil --bins)
bin="$root/target/release"
car=$("$bin/hps-sim" --print-car "$scenario")
if [ "$car" = full ] && [ -z "$controller" ]; then
    controller="$root/config/hpsd-fullcar.toml"
    echo "hil/run.sh: a full-car scenario: hpsd runs config/hpsd-fullcar.toml (CAN FD, corners 0-3)"
fi
if [ -n "$controller" ] && ! "$bin/hpsd" --check-config "$controller" >/dev/null; then
    echo "hil/run.sh: $controller is not a valid hpsd configuration" >&2
    exit 2
fi
rm -f "$out"/candump.log "$out"/baseline.log "$out"/report.json "$out"/plant-metrics.json "$out"/plant.csv "$out"/guest.rc

case $mode in
    host)
        need_tools candump ip
        if ! ip link show vcan0 >/dev/null 2>&1; then
            host_has_vcan || {
                echo "hil/run.sh: vcan0 missing and cannot be created here; as root: modprobe vcan && ip link add dev vcan0 type vcan && ip link set vcan0 mtu 72 && ip link set vcan0 up (or use --vm)" >&2
                exit 1
            }
        fi
        if [ "$(id -u)" -eq 0 ]; then ip link set vcan0 up; fi
        cfg_dir="$root/config"
        if [ -n "$controller" ]; then
            rm -rf "$out/in"; mkdir -p "$out/in"
            cp -r "$root/config" "$out/in/config"
            cp "$controller" "$out/in/config/hpsd.toml"
            cfg_dir="$out/in/config"
        fi
        BASELINE_S=$baseline RT_PRIO=$rt_prio sh "$here/session.sh" "$bin" "$cfg_dir" "$scenario" "$out" vcan0 $kill_at
        ;;
    vm)
        "$here/vm/deps.sh"
        stage="$out/in"
        rm -rf "$stage"
        mkdir -p "$stage"
        cp -r "$root/config" "$stage/config"
        [ -z "$controller" ] || cp "$controller" "$stage/config/hpsd.toml"
        # HPS_VM_PLANT_SUBSTEP: a coarser plant sub-step for the host clock,
        # where a TCG plant step costs ~100x the host's. The staged file is
        # what hps-sim is given too (--params DIR/in/config/plant.toml).
        if [ -n "${HPS_VM_PLANT_SUBSTEP:-}" ]; then
            sed -i "s/^max_substep_s = [0-9.e-]*/max_substep_s = $HPS_VM_PLANT_SUBSTEP/" \
                "$stage/config/plant.toml"
            grep -q "^max_substep_s = $HPS_VM_PLANT_SUBSTEP" "$stage/config/plant.toml"
        fi
        cp "$here/session.sh" "$here/faults.sh" "$stage/"
        case $scenario in
            "$root/config/"*) guest_scenario="/share/in/config/${scenario#"$root/config/"}" ;;
            *) cp "$scenario" "$stage/config/scenarios/"
               guest_scenario="/share/in/config/scenarios/$(basename "$scenario")" ;;
        esac
        if [ "$faults" -eq 1 ]; then
            cat > "$out/guest.sh" <<GUEST
#!/bin/sh
sh /share/in/faults.sh /share/bin /share/in/config /share vcan0 $fault_car
GUEST
        else
            cat > "$out/guest.sh" <<GUEST
#!/bin/sh
BASELINE_S=$baseline RT_PRIO=${rt_prio:-50} sh /share/in/session.sh /share/bin /share/in/config $guest_scenario /share vcan0 $kill_at
GUEST
        fi
        duration=$("$bin/hps-sim" --print-duration "$scenario")
        timeout=$(awk -v d="$duration" -v b="${baseline:-0}" 'BEGIN { printf "%d", (d + b) * 12 + 240 }')
        guest_rc=0
        "$here/vm/run-vm.sh" --kernel "$kernel" --share "$out" --timeout "$timeout" --clock "$vm_clock" \
            --bin "$bin/hpsd" --bin "$bin/hps-plant" --bin "$bin/hps-inject" || guest_rc=$?
        # A fault session that stopped on a failed injection still gets its
        # report (which says so); a HIL session that failed ends here.
        [ "$guest_rc" -eq 0 ] || [ "$faults" -eq 1 ] || exit "$guest_rc"
        ;;
    *) usage ;;
esac

if [ "$faults" -eq 1 ]; then
    report_rc=0
    python3 "$here/faults_report.py" "$out" || report_rc=$?
    [ "${guest_rc:-0}" -eq 0 ] || { echo "hil/run.sh: the fault session failed (exit $guest_rc)" >&2; exit "$guest_rc"; }
    exit "$report_rc"
fi
clock=host
[ "$mode" = host ] || clock=$vm_clock
report_args=(--dir "$out" --scenario "$scenario" --mode "$mode" --clock "$clock")
[ "$mode" = host ] || report_args+=(--kernel "$kernel")
[ -z "$kill_at" ] || report_args+=(--kill-plant-at "$kill_at")
"$bin/hps-report" "${report_args[@]}"
