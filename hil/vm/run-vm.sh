#!/usr/bin/env bash
# Boot Debian's kernel under QEMU (TCG) with the cached base initramfs, share
# DIR with the guest over 9p at /share, run DIR/guest.sh there and exit with
# its status.
#
# usage: hil/vm/run-vm.sh --share DIR [--bin FILE]... [--timeout SECONDS]
#                         [--smp N] [--mem MB] [--clock virtual|host]
#                         [--userland busybox|systemd] [--layer DIR]
#                         [--kernel rt|stock]
#
# --kernel boots that flavour of Debian's kernel (hil/vm/kernel.sh,
# hps_kernel_meta); without it, the meta-package in $HPS_KERNEL_META, else
# stock.
#
# --userland (default busybox) is what boots:
#   busybox  the small image of build-initramfs.sh; its /init sets up vcan0,
#            runs guest.sh as PID 1's child and powers off (seconds to boot).
#   systemd  the Debian userland of build-rootfs.sh with systemd as PID 1
#            (rdinit=/sbin/init). hps-vm-guest.service runs guest.sh once the
#            system is up; vcan0 is whatever the booted units make of it.
#            --layer DIR is packed as a second cpio archive over the image
#            (an install of the project: hil/install.sh DESTDIR=DIR);
#            --bin is not taken (install into the layer instead).
#
# --clock (default: $HPS_VM_CLOCK, else virtual) is the guest's time base:
#   virtual  QEMU's instruction counting (-icount shift=0,sleep=off): guest
#            time advances 1 ns per guest instruction, and jumps over idle
#            time. The guest is a deterministic 1-GIPS, 1-vCPU machine whose
#            timing does not depend on the host's load or on the hypervisor
#            the host itself runs under (an idle host here showed 22 ms
#            stalls). QEMU 7.2 hangs at SMP bring-up under icount: 1 vCPU.
#   host     multi-threaded TCG on the wall clock (--smp vCPUs, default 2):
#            timing is emulation-dominated and varies with the host's load.
#
# In the guest: vcan0 exists and is up, PATH starts with /share/bin, and
# /share/lib (libraries of --bin files that the base image lacks) is on
# LD_LIBRARY_PATH. Results: DIR/guest.rc (exit status), DIR/console.log
# (serial console), DIR/guest.uptime (guest uptime at guest.sh start, end).
set -euo pipefail

HPS_VM_DIR=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)

usage() {
    sed -n '6,9p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//' >&2
    exit 2
}

share="" timeout=600 smp="" mem="" clock=${HPS_VM_CLOCK:-virtual}
userland=busybox layer=""
bins=()
# shellcheck source=SCRIPTDIR/kernel.sh
source "$HPS_VM_DIR/kernel.sh"
while (($#)); do
    case $1 in
        --share) share=${2:?--share needs DIR}; shift 2 ;;
        --bin) bins+=("${2:?--bin needs FILE}"); shift 2 ;;
        --timeout) timeout=${2:?--timeout needs SECONDS}; shift 2 ;;
        --smp) smp=${2:?--smp needs N}; shift 2 ;;
        --mem) mem=${2:?--mem needs MB}; shift 2 ;;
        --clock) clock=${2:?--clock needs virtual or host}; shift 2 ;;
        --userland) userland=${2:?--userland needs busybox or systemd}; shift 2 ;;
        --layer) layer=${2:?--layer needs DIR}; shift 2 ;;
        --kernel) HPS_KERNEL_META=$(hps_kernel_meta "${2-}" run-vm) || exit 2; export HPS_KERNEL_META; shift 2 ;;
        -h | --help) usage ;;
        *) echo "run-vm: unknown argument: $1" >&2; usage ;;
    esac
done
[[ -n $share ]] || { echo "run-vm: --share DIR is required" >&2; usage; }
[[ -d $share ]] || { echo "run-vm: share dir $share does not exist" >&2; exit 2; }
share=$(cd "$share" && pwd)
[[ -f $share/guest.sh ]] || { echo "run-vm: $share/guest.sh missing (the script the guest runs)" >&2; exit 2; }
[[ $timeout =~ ^[0-9]+$ && $smp =~ ^[0-9]*$ && $mem =~ ^[0-9]*$ ]] ||
    { echo "run-vm: --timeout, --smp and --mem take whole numbers" >&2; exit 2; }
case $clock in
    virtual)
        [[ -z $smp || $smp == 1 ]] ||
            { echo "run-vm: --clock virtual runs 1 vCPU (QEMU hangs at SMP bring-up under icount); drop --smp $smp or use --clock host" >&2; exit 2; }
        smp=1
        accel=(-accel tcg,thread=single -icount shift=0,sleep=off) ;;
    host)
        smp=${smp:-2}
        accel=(-accel tcg,thread=multi) ;;
    *) echo "run-vm: --clock $clock: use virtual or host" >&2; exit 2 ;;
esac

append="console=ttyS0 quiet panic=-1 tsc=reliable"
case $userland in
    busybox)
        [[ -z $layer ]] || { echo "run-vm: --layer needs --userland systemd" >&2; exit 2; }
        mem=${mem:-1024}
        # shellcheck source=SCRIPTDIR/build-initramfs.sh
        source "$HPS_VM_DIR/build-initramfs.sh"
        hps_vm_initramfs
        initrd=$HPS_INITRD ;;
    systemd)
        ((${#bins[@]} == 0)) || { echo "run-vm: --userland systemd takes no --bin; install into a --layer" >&2; exit 2; }
        # The whole userland unpacks into RAM (about 200 MB).
        mem=${mem:-1536}
        # shellcheck source=SCRIPTDIR/build-rootfs.sh
        source "$HPS_VM_DIR/build-rootfs.sh"
        hps_vm_rootfs
        initrd=$HPS_ROOTFS
        if [[ -n $layer ]]; then
            [[ -d $layer ]] || { echo "run-vm: --layer $layer is not a directory" >&2; exit 2; }
            # The kernel unpacks concatenated archives in order, the later
            # one's files over the earlier's.
            tmpinitrd=$(mktemp /tmp/hps-vm-initrd.XXXXXX)
            trap 'rm -f "$tmpinitrd"' EXIT
            cp "$HPS_ROOTFS" "$tmpinitrd"
            (cd "$layer" && find . -mindepth 1 | LC_ALL=C sort | cpio -o -H newc -R 0:0 --quiet) | gzip -1 >>"$tmpinitrd"
            initrd=$tmpinitrd
        fi
        append+=" rdinit=/sbin/init systemd.wants=hps-vm-guest.service systemd.show_status=false" ;;
    *) echo "run-vm: --userland $userland: use busybox or systemd" >&2; exit 2 ;;
esac

# Per-run binaries go into the share, with any library the base image lacks.
if ((${#bins[@]})); then
    mkdir -p "$share/bin"
    for b in "${bins[@]}"; do
        [[ -f $b ]] || { echo "run-vm: --bin $b: no such file" >&2; exit 2; }
        cp -L "$b" "$share/bin/"
        chmod +x "$share/bin/$(basename "$b")"
        while read -r lib; do
            [[ $lib == /* ]] || continue
            if ! grep -qxF "$lib" "$HPS_INITRD.files"; then
                mkdir -p "$share/lib"
                echo "run-vm: $(basename "$b") needs $lib: copied to share/lib" >&2
                cp -L "$lib" "$share/lib/"
            fi
        done < <(ldd "$b" 2>/dev/null | grep -o '/[^ ]*' | sort -u || true)
    done
fi

rm -f "$share/guest.rc" "$share/guest.uptime" "$share/console.log"
console=$share/console.log

echo "run-vm: booting $HPS_KVER with the $userland userland (TCG, $clock clock, ${smp} vCPU, ${mem} MB, timeout ${timeout}s), console: $console" >&2
start=$(date +%s.%N)
# tsc=reliable: TCG's per-vCPU TSCs all follow the host clock, but the guest
# marks them unsynchronised and falls back to the slow emulated HPET.
# -cpu qemu64 (SSE2, no AVX/FMA): with -cpu max, glibc picks its FMA and AVX2
# routines, which TCG emulates slowly; a plant step took 280-330 us of guest
# time against 130 us with qemu64 (host clock, same run). The project's
# binaries target baseline x86-64 and need nothing more.
set +e
timeout -k 10 "$timeout" qemu-system-x86_64 \
    "${accel[@]}" -cpu "${HPS_VM_CPU:-qemu64}" -smp "$smp" -m "$mem" \
    -nodefaults -no-user-config -display none -monitor none \
    -serial "file:$console" -no-reboot \
    -kernel "$HPS_VMLINUX" -initrd "$initrd" \
    -append "$append ${HPS_VM_APPEND:-}" \
    -fsdev "local,id=share,path=$share,security_model=none" \
    -device virtio-9p-pci,fsdev=share,mount_tag=share \
    </dev/null
qrc=$?
set -e
end=$(date +%s.%N)
wall=$(awk -v a="$start" -v b="$end" 'BEGIN { printf "%.1f", b - a }')

fail_tail() {
    echo "run-vm: last lines of $console:" >&2
    tail -n 40 "$console" >&2 2>/dev/null || echo "(no console output)" >&2
}
if ((qrc == 124 || qrc == 137)); then
    echo "run-vm: TIMEOUT: guest still running after ${timeout}s; QEMU killed (wall ${wall}s)" >&2
    fail_tail
    exit 124
fi
if ((qrc != 0)); then
    echo "run-vm: qemu-system-x86_64 exited with status $qrc (wall ${wall}s)" >&2
    fail_tail
fi
if [[ ! -s $share/guest.rc ]]; then
    echo "run-vm: FAIL: no $share/guest.rc: guest.sh did not run to the end; see $console" >&2
    fail_tail
    exit 1
fi
rc=$(head -n1 "$share/guest.rc")
boot=$(head -n1 "$share/guest.uptime" 2>/dev/null || echo "?")
echo "run-vm: guest.sh exit status $rc; boot to guest.sh ${boot}s (guest uptime), wall ${wall}s" >&2
if [[ $rc != 0 ]]; then
    fail_tail
fi
[[ $rc =~ ^[0-9]+$ ]] || { echo "run-vm: bad guest.rc: $rc" >&2; exit 1; }
exit "$rc"
