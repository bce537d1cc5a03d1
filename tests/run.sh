#!/usr/bin/env bash
# The one test entry: formatting, lints, unit and integration tests, the
# tuner sharded on a single-node Slurm (tests/slurm_tune.sh), the
# cantools cross-check of the protocol, mutation testing of the safety layer
# (cargo-mutants, tests/mutants.sh), the systemd unit checks, the HIL
# runs over SocketCAN in a VM, and the installed units booted under systemd
# as PID 1 in a VM.
#
#   tests/run.sh            everything
#   tests/run.sh --no-vm    skip the VM HIL runs (no QEMU needed)
#
# Downloads and built images are cached under ${HPS_CACHE:-~/.cache/hps}.
set -uo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root" || exit 2
export HPS_CACHE=${HPS_CACHE:-$HOME/.cache/hps}
vm=1
for a in "$@"; do
    case $a in
        --no-vm) vm=0 ;;
        *) echo "tests/run.sh: unknown argument $a" >&2; exit 2 ;;
    esac
done

passed=0 failed=0 failures=()
step() {
    local name=$1; shift
    local t0=$SECONDS
    echo "=== $name"
    if "$@"; then
        passed=$((passed + 1))
        echo "--- ok: $name ($((SECONDS - t0)) s)"
    else
        failed=$((failed + 1))
        failures+=("$name")
        echo "--- FAILED: $name ($((SECONDS - t0)) s)"
    fi
}

step "cargo fmt --check" cargo fmt --all -- --check
step "cargo clippy -D warnings" cargo clippy --workspace --all-targets --quiet -- -D warnings
step "cargo test --workspace" cargo test --workspace --release --quiet
step "tuner sharded on a single-node Slurm (2-task array)" tests/slurm_tune.sh
step "cantools cross-check" tests/cantools_crosscheck.sh
step "mutation testing of the safety layer (cargo-mutants)" tests/mutants.sh
if ! command -v systemd-analyze >/dev/null && [ "$(id -u)" -eq 0 ]; then
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq systemd >/dev/null
fi
if command -v systemd-analyze >/dev/null; then
    step "systemd units (verify, security, install)" tests/systemd_checks.sh
else
    failed=$((failed + 1)); failures+=("systemd units: no systemd-analyze (apt-get install systemd)")
fi
if [ "$vm" -eq 1 ]; then
    step "HIL over SocketCAN in the VM" tests/hil_vm.sh
    step "bus loss and recovery in the VM" tests/hil_bus_recovery.sh
    step "fault injection in the VM (faults.json)" hil/run.sh --vm --faults --out out/ci/faults
    step "full-car fault injection in the VM (faults.json)" hil/run.sh --vm --faults --car full --out out/ci/faults-fullcar
    step "systemd as PID 1 in the VM (install, READY, watchdog, journal)" tests/systemd_vm.sh
    step "performance figures: hil/bench.sh --short writes a complete perf.json (figures not judged)" \
        hil/bench.sh --short --out out/ci/perf
fi

echo
[ ${#failures[@]} -eq 0 ] || printf 'failed: %s\n' "${failures[@]}"
echo "tests/run.sh: $passed passed, $failed failed"
[ "$failed" -eq 0 ]
