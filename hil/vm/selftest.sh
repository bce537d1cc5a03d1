#!/usr/bin/env bash
# Self-test of the VM harness: boots the guest, checks vcan0, passes frames
# with can-utils and checks on the host that they all arrived. Prints the
# boot-to-guest.sh time, the wall time and the rate cangen -g 1 reaches.
#
# usage: hil/vm/selftest.sh [--rust] [--keep]
#   --rust  also build a small Rust binary (cargo, in a temp dir) that opens
#           a raw CAN socket, pass it with --bin and run it in the guest
#   --keep  keep the share dir (console.log, dump.log) and print its path
set -euo pipefail

HPS_VM_DIR=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
rust=0 keep=0
for a in "$@"; do
    case $a in
        --rust) rust=1 ;;
        --keep) keep=1 ;;
        *) echo "selftest: unknown argument $a (usage: selftest.sh [--rust] [--keep])" >&2; exit 2 ;;
    esac
done

work=$(mktemp -d "${TMPDIR:-/tmp}/hps-vm-selftest.XXXXXX")
share=$work/share
mkdir -p "$share"
if ((keep)); then
    trap 'echo "selftest: share kept in $share" >&2' EXIT
else
    trap 'rm -rf "$work"' EXIT
fi

nsend=5 ngen=1000
runargs=(--share "$share" --timeout "${HPS_VM_TIMEOUT:-600}")

if ((rust)); then
    command -v cargo >/dev/null || { echo "selftest: --rust needs cargo" >&2; exit 2; }
    echo "selftest: building the Rust probe in $work/vmprobe" >&2
    mkdir -p "$work/vmprobe/src"
    cat >"$work/vmprobe/Cargo.toml" <<'TOML'
[package]
name = "vmprobe"
version = "0.1.0"
edition = "2021"

[dependencies]
libc = "0.2"

[workspace]
TOML
    cat >"$work/vmprobe/src/main.rs" <<'RS'
// Opens a raw CAN socket and binds it to vcan0: proves the guest's library
// set runs a Rust release binary and that SocketCAN is there.
fn main() {
    let fd = unsafe { libc::socket(libc::PF_CAN, libc::SOCK_RAW, libc::CAN_RAW) };
    if fd < 0 {
        eprintln!("vmprobe: socket(PF_CAN) failed: {}", std::io::Error::last_os_error());
        std::process::exit(1);
    }
    let name = std::ffi::CString::new("vcan0").unwrap();
    let ifindex = unsafe { libc::if_nametoindex(name.as_ptr()) };
    if ifindex == 0 {
        eprintln!("vmprobe: no vcan0");
        std::process::exit(1);
    }
    let mut addr: libc::sockaddr_can = unsafe { std::mem::zeroed() };
    addr.can_family = libc::AF_CAN as libc::sa_family_t;
    addr.can_ifindex = ifindex as libc::c_int;
    let rc = unsafe {
        libc::bind(
            fd,
            &addr as *const libc::sockaddr_can as *const libc::sockaddr,
            std::mem::size_of::<libc::sockaddr_can>() as libc::socklen_t,
        )
    };
    if rc < 0 {
        eprintln!("vmprobe: bind failed: {}", std::io::Error::last_os_error());
        std::process::exit(1);
    }
    println!("vmprobe: raw CAN socket fd {} bound to vcan0 (ifindex {}), {:.3}", fd, ifindex, (2.0f64).sqrt());
}
RS
    (cd "$work/vmprobe" && CARGO_TARGET_DIR="$work/vmprobe/target" cargo build --release --quiet)
    runargs+=(--bin "$work/vmprobe/target/release/vmprobe")
fi

cat >"$share/guest.sh" <<EOF
set -eu
ip link show vcan0 >/share/link.txt
grep -q '<[^>]*\bUP\b' /share/link.txt || { echo "selftest: vcan0 not UP"; cat /share/link.txt; exit 10; }
if [ -x /share/bin/vmprobe ]; then vmprobe || exit 11; fi
candump -L vcan0 >/share/dump.log &
dump=\$!
sleep 1
i=0
while [ \$i -lt $nsend ]; do cansend vcan0 123#DEADBEEF; i=\$((i + 1)); done
read -r t0 _ </proc/uptime
cangen vcan0 -g 1 -n $ngen
read -r t1 _ </proc/uptime
echo "\$t0 \$t1" >/share/cangen.uptime
sleep 1
kill \$dump
wait \$dump || true
EOF

start=$(date +%s.%N)
"$HPS_VM_DIR/run-vm.sh" "${runargs[@]}" || fail "run-vm.sh exited with status $?"
end=$(date +%s.%N)

fail() {
    echo "selftest: FAIL: $*" >&2
    echo "selftest: 0 passed, 1 failed"
    exit 1
}
[[ -f $share/dump.log ]] || fail "no dump.log from the guest"
got_send=$(grep -c ' vcan0 123#DEADBEEF$' "$share/dump.log" || true)
got_gen=$(grep -c -v ' vcan0 123#DEADBEEF$' "$share/dump.log" || true)
((got_send == nsend)) || fail "cansend: $got_send of $nsend frames in dump.log"
((got_gen == ngen)) || fail "cangen: $got_gen of $ngen frames in dump.log"
if ((rust)); then
    grep -q 'vmprobe: raw CAN socket' "$share/console.log" || fail "Rust probe printed nothing"
    echo "selftest: Rust probe ran: $(grep -m1 'vmprobe:' "$share/console.log" | tr -d '\r')" >&2
fi

boot=$(head -n1 "$share/guest.uptime")
read -r t0 t1 <"$share/cangen.uptime"
# rate from candump's timestamps of the cangen frames, and from uptime
rate_ts=$(grep -v ' vcan0 123#DEADBEEF$' "$share/dump.log" |
    awk -F'[()]' 'NR == 1 { a = $2 } { b = $2; n++ } END { if (b > a) printf "%.0f", (n - 1) / (b - a); else print "?" }')
rate_up=$(awk -v a="$t0" -v b="$t1" -v n="$ngen" 'BEGIN { if (b > a) printf "%.0f", n / (b - a); else print "?" }')
wall=$(awk -v a="$start" -v b="$end" 'BEGIN { printf "%.1f", b - a }')
echo "selftest: PASS: $got_send cansend + $got_gen cangen frames seen by candump"
echo "selftest: boot to guest.sh ${boot}s (guest uptime), total wall ${wall}s"
echo "selftest: cangen -g 1 in guest: ${rate_ts} frames/s (candump timestamps), ${rate_up} frames/s (uptime around cangen)"
echo "selftest: 1 passed, 0 failed"
