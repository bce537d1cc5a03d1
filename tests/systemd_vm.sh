#!/usr/bin/env bash
# systemd deployment, end to end: boot a Debian userland with systemd as
# PID 1 in the VM, with the project installed by hil/install.sh and hpsd
# enabled the way a user enables it, then check what it did.
#
#   tests/systemd_vm.sh [--out DIR] [--kernel rt|stock]
#
# --out     default out/ci/systemd-vm
# --kernel  the guest's Debian kernel: rt (default) is linux-image-rt-amd64,
#           PREEMPT_RT, the kernel the README tells a car's computer to run;
#           stock is linux-image-amd64 (PREEMPT_DYNAMIC), the other VM tests'.
#           On rt the cycle must not overrun at all; on stock, where the exec
#           setup of another sandboxed unit can hold the cycle past a period
#           (measured: once per hps-plant.service start, late by up to
#           1.5 ms), at most 0.1 % of its cycles may overrun.
#
# The userland is debootstrap's minbase with systemd, udev, can-utils
# (hil/vm/build-rootfs.sh, cached under ${HPS_CACHE:-~/.cache/hps}/vm). The
# install is a layer over it: `hil/install.sh DESTDIR=layer`, then
# `systemctl --root=layer enable hpsd.service`. The one departure from the
# shipped files is /etc/hps/hpsd.toml with the real-time settings on
# (SCHED_FIFO 50, mlockall), which a bench or car sets too: the test shows
# the unit grants them without capabilities.
#
# The guest runs tests/systemd_vm_guest.sh; tests/systemd_vm_checks.py judges
# DIR/share/results and writes DIR/systemd-vm.json with the figures
# (boot to READY, watchdog restart times).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
out=$root/out/ci/systemd-vm
kernel=rt
while [ $# -gt 0 ]; do
    case $1 in
        --out) out=${2:?--out needs DIR}; shift ;;
        --kernel) kernel=${2:?--kernel needs rt or stock}; shift ;;
        *) echo "systemd_vm.sh: unknown argument $1" >&2; exit 2 ;;
    esac
    shift
done
# shellcheck source=../hil/vm/kernel.sh
source hil/vm/kernel.sh
# Exported: the rootfs (hil/vm/build-rootfs.sh) and the boot take this kernel.
HPS_KERNEL_META=$(hps_kernel_meta "$kernel" systemd_vm.sh) || exit 2
export HPS_KERNEL_META
rm -rf "$out"
layer=$out/layer share=$out/share
mkdir -p "$layer" "$share/bin"

cargo build --release --quiet -p hps -p hps-hil --bin hpsd --bin hps-plant --bin hps-freeze
hil/install.sh DESTDIR="$layer"
# The bench's real-time settings (the shipped default is off).
sed -e 's/^sched_fifo_priority = 0 /sched_fifo_priority = 50 /' \
    -e 's/^lock_memory = false/lock_memory = true /' config/hpsd.toml >"$layer/etc/hps/hpsd.toml"
grep -q '^sched_fifo_priority = 50' "$layer/etc/hps/hpsd.toml" &&
    grep -q '^lock_memory = true' "$layer/etc/hps/hpsd.toml" ||
    { echo "systemd_vm.sh: could not set the real-time keys in hpsd.toml" >&2; exit 1; }
target/release/hpsd --check-config "$layer/etc/hps/hpsd.toml" >/dev/null
# Enable as a user would (README: systemctl enable --now hpsd).
# (The layer holds only the install, hence no multi-user.target to find.)
systemctl --root="$layer" enable hpsd.service 2> >(grep -v 'non-existent unit multi-user.target' >&2)
test -L "$layer/etc/systemd/system/multi-user.target.wants/hpsd.service"

# Test tools, not part of the install, reach the guest through the share.
cp target/release/hps-freeze "$share/bin/"
cp tests/systemd_vm_guest.sh "$share/guest.sh"

hil/vm/run-vm.sh --userland systemd --layer "$layer" --share "$share" --timeout 900

py=${HPS_CACHE:-$HOME/.cache/hps}/venv/bin/python
[ -x "$py" ] && "$py" -c 'import cantools' 2>/dev/null || tests/cantools_crosscheck.sh >/dev/null
"$py" tests/systemd_vm_checks.py "$share/results" --dbc config/hps.dbc --kernel "$kernel" \
    --json "$out/systemd-vm.json"
