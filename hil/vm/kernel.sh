#!/usr/bin/env bash
# Fetch and unpack Debian's kernel (the package linux-image-amd64 depends on)
# into ${HPS_CACHE:-$HOME/.cache/hps}/kernel/<version>/, reusing that cache.
# HPS_KERNEL_META names another meta-package (linux-image-rt-amd64: the
# PREEMPT_RT flavour); HPS_KERNEL_PKG names the versioned package itself.
#
# Executed: prints shell assignments
#   HPS_KVER=...  HPS_VMLINUZ=...  HPS_VMLINUX=...  HPS_MODDIR=...
# HPS_VMLINUX is the uncompressed kernel QEMU boots fastest (or vmlinuz).
# Sourced: defines hps_vm_kernel, which sets and exports the same variables.
set -euo pipefail

# hps_kernel_meta FLAVOUR [WHO]: the meta-package of one of the project's
# kernel flavours (the scripts' --kernel): rt is linux-image-rt-amd64
# (PREEMPT_RT), stock is linux-image-amd64 (PREEMPT_DYNAMIC). Anything else:
# "WHO: --kernel FLAVOUR: use rt or stock" on stderr and status 2.
hps_kernel_meta() {
    case ${1-} in
        rt) echo linux-image-rt-amd64 ;;
        stock) echo linux-image-amd64 ;;
        *) echo "${2:-hil/vm/kernel.sh}: --kernel ${1-}: use rt or stock" >&2; return 2 ;;
    esac
}

hps_vm_kernel() {
    local cache=${HPS_CACHE:-$HOME/.cache/hps}
    local pkg=${HPS_KERNEL_PKG:-}
    local meta=${HPS_KERNEL_META:-linux-image-amd64}
    # Versioned packages of the flavour: linux-image-6.1.0-N-amd64 or -rt-amd64.
    local glob='*[0-9]-amd64'
    [[ $meta == linux-image-rt-amd64 ]] && glob='*-rt-amd64'
    if [[ -z $pkg ]]; then
        pkg=$(apt-cache depends "$meta" 2>/dev/null |
            sed -n 's/^ *Depends: *\(linux-image-[0-9][^ ]*-amd64\)$/\1/p' | head -n1 || true)
        if [[ -z $pkg ]]; then
            if [[ $(id -u) -eq 0 ]]; then
                echo "hil/vm/kernel.sh: apt-cache knows no $meta; running apt-get update" >&2
                apt-get update >&2
                pkg=$(apt-cache depends "$meta" 2>/dev/null |
                    sed -n 's/^ *Depends: *\(linux-image-[0-9][^ ]*-amd64\)$/\1/p' | head -n1 || true)
            fi
        fi
        if [[ -z $pkg ]]; then
            # Offline fallback: newest kernel already in the cache.
            local cached
            cached=$(find "$cache/kernel" -mindepth 1 -maxdepth 1 -type d -name "$glob" 2>/dev/null | sort -V | tail -n1 || true)
            if [[ -n $cached && -f $cached/.complete ]]; then
                echo "hil/vm/kernel.sh: apt-cache gave no kernel package; using cached $(basename "$cached")" >&2
                pkg=linux-image-$(basename "$cached")
            else
                echo "hil/vm/kernel.sh: cannot find the package $meta depends on (apt-cache depends $meta); run apt-get update" >&2
                return 1
            fi
        fi
    fi
    local kver=${pkg#linux-image-}
    local dir=$cache/kernel/$kver
    if [[ ! -f $dir/.complete && -f $dir/lib/modules/$kver/modules.order ]]; then
        # unpacked by an earlier run that did not finish: just index it
        depmod -b "$dir" "$kver" && touch "$dir/.complete"
    fi
    if [[ ! -f $dir/.complete ]]; then
        echo "hil/vm/kernel.sh: fetching $pkg into $dir" >&2
        local tmp
        tmp=$(mktemp -d "$cache/kernel/.tmp.XXXXXX" 2>/dev/null || { mkdir -p "$cache/kernel" && mktemp -d "$cache/kernel/.tmp.XXXXXX"; })
        # apt-get download writes into the current directory; as root it
        # drops privileges to _apt, which must be able to write there.
        chmod 0777 "$tmp"
        local -a aptopt=()
        [[ $(id -u) -eq 0 ]] && aptopt=(-o APT::Sandbox::User=root)
        if ! (cd "$tmp" && apt-get "${aptopt[@]}" download "$pkg" >&2); then
            rm -rf "$tmp"
            echo "hil/vm/kernel.sh: apt-get download $pkg failed" >&2
            return 1
        fi
        local deb
        deb=$(find "$tmp" -maxdepth 1 -name '*.deb' | head -n1)
        mkdir -p "$tmp/root"
        dpkg-deb -x "$deb" "$tmp/root"
        rm -f "$deb"
        # The package ships no modules.dep (its postinst runs depmod): make it.
        depmod -b "$tmp/root" "$kver"
        rm -rf "$dir"
        mv "$tmp/root" "$dir"
        rmdir "$tmp"
        touch "$dir/.complete"
    fi
    local vmlinuz=$dir/boot/vmlinuz-$kver
    local moddir=$dir/lib/modules/$kver
    [[ -f $vmlinuz ]] || { echo "hil/vm/kernel.sh: no $vmlinuz in the unpacked package" >&2; return 1; }
    [[ -f $moddir/modules.dep ]] || { echo "hil/vm/kernel.sh: no $moddir/modules.dep" >&2; return 1; }
    # Under TCG, the bzImage's own xz decompression takes ~10 s of emulated
    # time. QEMU boots the uncompressed ELF vmlinux directly (PVH entry,
    # CONFIG_PVH=y), so unpack it once here; fall back to vmlinuz if not.
    local vmlinux=$dir/boot/vmlinux-$kver
    if [[ ! -s $vmlinux ]] && grep -q '^CONFIG_PVH=y' "$dir/boot/config-$kver" 2>/dev/null; then
        echo "hil/vm/kernel.sh: unpacking $vmlinux (PVH boot)" >&2
        if ! python3 - "$vmlinuz" "$vmlinux.tmp" <<'PY'; then
import lzma, sys
data = open(sys.argv[1], "rb").read()
at = data.find(b"\xfd7zXZ\x00")
if at < 0:
    sys.exit("kernel.sh: no xz payload in " + sys.argv[1])
elf = lzma.LZMADecompressor().decompress(data[at:])
if elf[:4] != b"\x7fELF":
    sys.exit("kernel.sh: xz payload is not an ELF image")
open(sys.argv[2], "wb").write(elf)
PY
            echo "hil/vm/kernel.sh: could not unpack vmlinux; booting vmlinuz (slower)" >&2
        fi
        [[ -s $vmlinux.tmp ]] && mv "$vmlinux.tmp" "$vmlinux"
        rm -f "$vmlinux.tmp"
    fi
    [[ -s $vmlinux ]] || vmlinux=$vmlinuz
    export HPS_KVER=$kver HPS_VMLINUZ=$vmlinuz HPS_VMLINUX=$vmlinux HPS_MODDIR=$moddir
}

if [[ ${BASH_SOURCE[0]} == "$0" ]]; then
    hps_vm_kernel
    printf 'HPS_KVER=%q\nHPS_VMLINUZ=%q\nHPS_VMLINUX=%q\nHPS_MODDIR=%q\n' "$HPS_KVER" "$HPS_VMLINUZ" "$HPS_VMLINUX" "$HPS_MODDIR"
fi
