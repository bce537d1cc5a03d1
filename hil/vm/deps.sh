#!/usr/bin/env bash
# Ensure the host tools the VM harness needs are present.
# As root: installs the missing Debian packages with apt-get.
# Not root: prints the exact apt-get command to run and exits 1.
# Can be sourced (defines hps_vm_deps) or executed.
set -euo pipefail

# command-or-file -> Debian package
hps_vm_deps() {
    local -a need=()
    local pair tool pkg
    for pair in \
        "qemu-system-x86_64:qemu-system-x86" \
        "/bin/busybox:busybox-static" \
        "candump:can-utils" \
        "cangen:can-utils" \
        "cansend:can-utils" \
        "cpio:cpio" \
        "gzip:gzip" \
        "zstd:zstd" \
        "ip:iproute2" \
        "dpkg-deb:dpkg" \
        "depmod:kmod" \
        "apt-get:apt" \
        "python3:python3" \
        "ldd:libc-bin"; do
        tool=${pair%%:*}
        pkg=${pair#*:}
        if [[ $tool == /* ]]; then
            [[ -x $tool ]] && continue
        elif command -v "$tool" >/dev/null 2>&1; then
            continue
        fi
        need+=("$pkg")
    done
    # busybox must be the static build: the dynamic one would need its libs in the guest.
    if [[ -x /bin/busybox ]] && ! dpkg-query -W -f='${Status}' busybox-static 2>/dev/null | grep -q 'ok installed'; then
        if ldd /bin/busybox >/dev/null 2>&1; then
            need+=(busybox-static)
        fi
    fi
    # unique
    if ((${#need[@]} == 0)); then
        return 0
    fi
    mapfile -t need < <(printf '%s\n' "${need[@]}" | sort -u)
    if [[ $(id -u) -ne 0 ]]; then
        echo "hil/vm/deps.sh: missing host packages: ${need[*]}" >&2
        echo "run as root:  apt-get update && apt-get install -y --no-install-recommends ${need[*]}" >&2
        return 1
    fi
    echo "hil/vm/deps.sh: installing ${need[*]}" >&2
    export DEBIAN_FRONTEND=noninteractive
    if ! apt-get install -y --no-install-recommends "${need[@]}" >&2; then
        echo "hil/vm/deps.sh: install failed, running apt-get update once and retrying" >&2
        apt-get update >&2
        apt-get install -y --no-install-recommends "${need[@]}" >&2
    fi
}

if [[ ${BASH_SOURCE[0]} == "$0" ]]; then
    hps_vm_deps
    echo "hil/vm/deps.sh: host tools present" >&2
fi
