#!/usr/bin/env bash
# Build (or reuse) the cached Debian userland that boots with systemd as PID 1
# in the VM harness:
#   ${HPS_CACHE:-$HOME/.cache/hps}/vm/systemd-<kernel version>-<hash>.cpio.zst
#
# debootstrap --variant=minbase bookworm with systemd, udev, iproute2,
# can-utils and kmod; the CAN, 9p and virtio modules of Debian's kernel (the
# same set as the busybox image); systemd-networkd enabled; the host share
# mounted at /share from /etc/fstab; and hps-vm-guest.service, which runs
# /share/guest.sh once the system is up, records its exit status in
# /share/guest.rc and powers off. It is pulled in by the kernel command line
# (systemd.wants=hps-vm-guest.service, run-vm.sh --userland systemd), so the
# image boots to a plain multi-user system without it. No project file is in
# the image: each run installs the project with hil/install.sh into a layer
# that run-vm.sh appends as a second cpio archive.
#
# The image is rebuilt when its inputs change (kernel version, this script,
# the suite and package list); older images are removed.
#
# Executed: prints the image path. Sourced: defines hps_vm_rootfs, which sets
# and exports HPS_ROOTFS (and the HPS_KVER/HPS_VMLINUX/HPS_MODDIR of kernel.sh).
set -euo pipefail

HPS_VM_DIR=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
# shellcheck source=SCRIPTDIR/build-initramfs.sh
source "$HPS_VM_DIR/build-initramfs.sh"

HPS_ROOTFS_SUITE=${HPS_ROOTFS_SUITE:-bookworm}
HPS_ROOTFS_PACKAGES=systemd,systemd-sysv,udev,dbus,libnss-systemd,iproute2,can-utils,kmod,procps

# The Debian mirror of this machine's own apt sources (deb822 or one-line),
# else deb.debian.org.
_hps_mirror() {
    local m
    m=$(sed -n 's/^URIs: *\([^ ]*\/debian\)\/\{0,1\}$/\1/p' /etc/apt/sources.list.d/*.sources 2>/dev/null | head -n1 || true)
    [[ -n $m ]] || m=$(sed -n 's/^deb  *\(\[[^]]*\] *\)\{0,1\}\([^ ]*\/debian\)\/\{0,1\} .*/\2/p' /etc/apt/sources.list 2>/dev/null | head -n1 || true)
    printf '%s\n' "${m:-http://deb.debian.org/debian}"
}

_hps_rootfs_configure() {
    local root=$1
    # Only the modules the harness uses (all of them would triple the image).
    rm -rf "$root/lib/modules"
    local -a _hps_order=()
    _hps_copy_modules "$root" || return 1
    local kmods=$root/lib/modules/$HPS_KVER
    cp "$HPS_MODDIR"/modules.builtin* "$HPS_MODDIR/modules.order" "$kmods/"
    depmod -b "$root" "$HPS_KVER"
    # can-raw and vcan would also load on demand (socket(), netlink); listing
    # them makes vcan0's creation independent of module autoloading.
    printf '%s\n' can can_raw can_dev vcan >"$root/etc/modules-load.d/hps-can.conf"

    # The host share (run-vm.sh's -fsdev) at /share.
    mkdir -p "$root/share"
    cat >"$root/etc/fstab" <<'EOF'
# hps VM harness: the host's run directory
share /share 9p trans=virtio,version=9p2000.L,msize=262144,cache=none,rw 0 0
EOF
    echo hps-vm >"$root/etc/hostname"
    : >"$root/etc/machine-id"

    cat >"$root/etc/hps-vm/run-guest.sh" <<'EOF'
#!/bin/sh
# Run /share/guest.sh (hps-vm-guest.service), record its status, power off.
read -r up _ </proc/uptime
echo "hps-vm: guest.sh start uptime=$up"
echo "$up" >/share/guest.uptime
cd /share || exit 1
sh ./guest.sh
rc=$?
read -r up _ </proc/uptime
echo "hps-vm: guest.sh exit=$rc uptime=$up"
echo "$up" >>/share/guest.uptime
echo "$rc" >/share/guest.rc
sync
systemctl --no-block poweroff
EOF
    chmod 0755 "$root/etc/hps-vm/run-guest.sh"
    cat >"$root/etc/systemd/system/hps-vm-guest.service" <<'EOF'
[Unit]
Description=hps VM harness: run /share/guest.sh, then power off
RequiresMountsFor=/share
After=network.target

[Service]
Type=exec
ExecStart=/etc/hps-vm/run-guest.sh
StandardOutput=journal+console
StandardError=journal+console
EOF

    # A test machine without logins or periodic jobs: nothing of its own
    # competes with the units under test.
    local u
    for u in getty@tty1.service serial-getty@ttyS0.service console-getty.service \
        apt-daily.timer apt-daily-upgrade.timer dpkg-db-backup.timer e2scrub_all.timer \
        fstrim.timer systemd-tmpfiles-clean.timer e2scrub_reap.service getty-static.service; do
        ln -sf /dev/null "$root/etc/systemd/system/$u"
    done
    chroot "$root" systemctl enable systemd-networkd.service >/dev/null 2>&1
    # Drop what a test machine never reads.
    rm -rf "$root"/usr/share/{doc,man,info,locale,lintian} "$root"/var/cache/apt/* \
        "$root"/var/lib/apt/lists/* "$root"/var/log/*.log "$root"/usr/share/zoneinfo/right
}

hps_vm_rootfs() {
    hps_vm_deps
    hps_vm_kernel
    if ! command -v debootstrap >/dev/null; then
        if [[ $(id -u) -ne 0 ]]; then
            echo "build-rootfs: debootstrap missing; as root: apt-get install -y debootstrap" >&2
            return 1
        fi
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends debootstrap >&2
    fi
    local cache=${HPS_CACHE:-$HOME/.cache/hps}
    local inputs hash out
    inputs=$(
        echo "kernel $HPS_KVER suite $HPS_ROOTFS_SUITE packages $HPS_ROOTFS_PACKAGES"
        sha256sum <"$HPS_VM_DIR/build-rootfs.sh"
        sha256sum <"$HPS_VM_DIR/build-initramfs.sh"
        printf '%s\n' "${HPS_VM_MODULES[@]}" "${HPS_VM_MODULES_OPTIONAL[@]}"
    )
    hash=$(printf '%s\n' "$inputs" | sha256sum | cut -c1-16)
    out=$cache/vm/systemd-$HPS_KVER-$hash.cpio.zst
    if [[ ! -s $out ]]; then
        [[ $(id -u) -eq 0 ]] || { echo "build-rootfs: building $out needs root (debootstrap, chroot)" >&2; return 1; }
        mkdir -p "$cache/vm"
        local root mirror t0=$SECONDS
        mirror=$(_hps_mirror)
        root=$(mktemp -d "$cache/vm/.rootfs.XXXXXX")
        echo "build-rootfs: debootstrap $HPS_ROOTFS_SUITE from $mirror into $root" >&2
        local attempt=1
        until debootstrap --variant=minbase --include="$HPS_ROOTFS_PACKAGES" \
            "$HPS_ROOTFS_SUITE" "$root" "$mirror" >"$root.log" 2>&1; do
            tail -n 20 "$root.log" >&2
            if ((attempt == 2)); then
                rm -rf "$root" "$root.log"
                echo "build-rootfs: debootstrap failed twice" >&2
                return 1
            fi
            echo "build-rootfs: debootstrap failed; once more in 10 s (a mirror hiccup?)" >&2
            attempt=2
            sleep 10
            rm -rf "$root" && mkdir -p "$root"
        done
        _hps_rootfs_configure "$root"
        printf '%s\n' "$inputs" >"$root/etc/hps-vm/inputs"
        (cd "$root" && find . -mindepth 1 | LC_ALL=C sort | cpio -o -H newc --quiet) |
            zstd -q -T0 -6 >"$out.tmp"
        mv "$out.tmp" "$out"
        # Images of this kernel from older inputs go; other kernels' stay.
        find "$cache/vm" -maxdepth 1 -name "systemd-$HPS_KVER-*.cpio.zst" ! -name "${out##*/}" -delete
        echo "build-rootfs: $(du -h "$out" | cut -f1), $(du -sh "$root" | cut -f1) unpacked, $((SECONDS - t0)) s" >&2
        rm -rf "$root" "$root.log"
    fi
    export HPS_ROOTFS=$out
}

if [[ ${BASH_SOURCE[0]} == "$0" ]]; then
    hps_vm_rootfs
    printf '%s\n' "$HPS_ROOTFS"
fi
