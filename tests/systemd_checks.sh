#!/usr/bin/env bash
# Checks of the systemd integration, without systemd as PID 1:
#
#   1. hil/install.sh into a temporary DESTDIR installs every file, with the
#      units' paths rewritten to PREFIX (a non-default one, /opt/hps).
#   2. `systemd-analyze verify` of every installed unit prints nothing (no
#      error, no warning); ExecStart resolves against the DESTDIR root.
#   3. `systemd-analyze security --offline=yes` of the installed hpsd.service:
#      the overall exposure must be <= HPS_MAX_EXPOSURE (default 1.5); the
#      real-time needs must stay allowed (RLIMIT_RTPRIO/MEMLOCK, no
#      RestrictRealtime, sched_setscheduler/mlockall in the syscall filter).
#   4. A second install keeps edited configs (the shipped one as .new).
#   5. `hil/install.sh --uninstall` leaves no installed file but the configs.
#
# Prints the exposure and `systemd checks: N passed, M failed`; exits nonzero
# on any failure. Needs systemd-analyze (systemd >= 252) and the release
# binaries (hil/install.sh builds them when missing).
set -uo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
max_exposure=${HPS_MAX_EXPOSURE:-1.5}
prefix=/opt/hps
passed=0 failed=0
ok() { passed=$((passed + 1)); echo "ok: $*"; }
bad() { failed=$((failed + 1)); echo "FAILED: $*"; }
not() { ! "$@"; }
check() { # check DESCRIPTION COMMAND...
    local what=$1; shift
    if "$@"; then ok "$what"; else bad "$what"; fi
}

if ! command -v systemd-analyze >/dev/null; then
    echo "systemd-analyze not found (apt-get install systemd)" >&2
    echo "systemd checks: 0 passed, 1 failed"
    exit 1
fi

dest=$(mktemp -d /tmp/hps-systemd-checks.XXXXXX)
log=$dest.log
trap 'rm -rf "$dest" "$dest.verify" "$log"' EXIT

# 1. install
if "$root/hil/install.sh" DESTDIR="$dest" PREFIX="$prefix" >"$log" 2>&1; then
    ok "install into DESTDIR"
else
    cat "$log"; bad "install into DESTDIR"
fi
expected=(
    "$prefix/bin/hpsd" "$prefix/bin/hps-plant"
    /etc/systemd/system/hpsd.service /etc/systemd/system/hps-plant.service
    /etc/systemd/network/80-vcan0.netdev /etc/systemd/network/80-vcan0.network
    /etc/hps/hpsd.toml /etc/hps/plant.toml /etc/hps/lqg-quarter.toml
    "$prefix/share/hps/hps.dbc" "$prefix/share/hps/scenarios/paper.toml"
    "$prefix/share/doc/hps/systemd.md"
)
missing=()
for f in "${expected[@]}"; do [ -f "$dest$f" ] || missing+=("$f"); done
check "all files installed (missing: ${missing[*]:-none})" test ${#missing[@]} -eq 0
check "installed hpsd runs (--version)" "$dest$prefix/bin/hpsd" --version
units=("$dest"/etc/systemd/system/*.service)
check "ExecStart paths follow PREFIX" \
    grep -q "^ExecStart=$prefix/bin/hpsd --config /etc/hps/hpsd.toml\$" "$dest/etc/systemd/system/hpsd.service"
check "plant scenario path follows PREFIX" \
    grep -q "^ExecStart=$prefix/bin/hps-plant .* $prefix/share/hps/scenarios/paper.toml\$" "$dest/etc/systemd/system/hps-plant.service"
check "no /usr/local left in installed units" bash -c '! grep -v "^#" "$@" | grep /usr/local' _ "${units[@]}"
check "vcan0 netdev" grep -qx "Kind=vcan" "$dest/etc/systemd/network/80-vcan0.netdev"
check "vcan0 netdev carries CAN FD (MTU 72)" grep -qx "MTUBytes=72" "$dest/etc/systemd/network/80-vcan0.netdev"
check "vcan0 network matches vcan0" grep -qx "Name=vcan0" "$dest/etc/systemd/network/80-vcan0.network"

# 2. verify: clean, i.e. nothing printed at all. The root is a copy of the
# install plus the distribution's own units (sysinit.target, ...), so that
# both ExecStart and the default dependencies resolve inside it.
vroot=$dest.verify
rm -rf "$vroot"; cp -a "$dest" "$vroot"
mkdir -p "$vroot/usr/lib/systemd"
cp -a "$(systemd-analyze unit-paths | grep -m1 -E '^/(usr/)?lib/systemd/system$' || echo /lib/systemd/system)" \
    "$vroot/usr/lib/systemd/system"
for u in "${units[@]}"; do
    out=$(SYSTEMD_LOG_LEVEL=notice systemd-analyze verify --root="$vroot" "$vroot${u#"$dest"}" 2>&1)
    rc=$?
    if [ $rc -eq 0 ] && [ -z "$out" ]; then
        ok "systemd-analyze verify $(basename "$u")"
    else
        printf '%s\n' "$out"
        bad "systemd-analyze verify $(basename "$u") (rc $rc)"
    fi
done
rm -rf "$vroot"

# 3. security exposure of hpsd.service.
sec=$(systemd-analyze security --offline=yes --root="$dest" --no-pager \
    "$dest/etc/systemd/system/hpsd.service" 2>&1)
exposure=$(printf '%s\n' "$sec" | sed -n 's/.*Overall exposure level for hpsd.service: \([0-9.]*\).*/\1/p')
echo "hpsd.service exposure: ${exposure:-unparsed} (limit $max_exposure)"
if [ -n "$exposure" ] && awk -v e="$exposure" -v m="$max_exposure" 'BEGIN { exit !(e <= m) }'; then
    ok "exposure $exposure <= $max_exposure"
else
    printf '%s\n' "$sec" | grep '✗'
    bad "exposure ${exposure:-unparsed} > $max_exposure"
fi
svc=$dest/etc/systemd/system/hpsd.service
check "Type=notify with the watchdog" grep -q '^WatchdogSec=2s$' "$svc"
check "SCHED_FIFO allowed (RestrictRealtime=no, LimitRTPRIO)" \
    bash -c 'grep -qx RestrictRealtime=no "$1" && grep -q "^LimitRTPRIO=[1-9]" "$1"' _ "$svc"
check "mlockall allowed (LimitMEMLOCK=infinity)" grep -qx 'LimitMEMLOCK=infinity' "$svc"
filter_allows() { # the unit's SystemCallFilter lines allow syscall $1
    local sc=$1 allow deny
    allow=$(sed -n 's/^SystemCallFilter=\([^~].*\)/\1/p' "$svc")
    deny=$(sed -n 's/^SystemCallFilter=~\(.*\)/\1/p' "$svc")
    local g
    for g in $deny; do systemd-analyze syscall-filter "$g" | grep -qw "$sc" && return 1; done
    for g in $allow; do
        if [ "${g#@}" = "$g" ]; then [ "$g" = "$sc" ] && return 0; continue; fi
        syscall_in_group "$g" "$sc" && return 0
    done
    return 1
}
syscall_in_group() { # recursive: group $1 (with nested @groups) has $2
    local line
    while read -r line; do
        case $line in
            ''|'#'*|@"${1#@}") ;;
            @*) syscall_in_group "$line" "$2" && return 0 ;;
            *) [ "$line" = "$2" ] && return 0 ;;
        esac
    done < <(systemd-analyze syscall-filter "$1")
    return 1
}
for sc in sched_setscheduler mlockall sched_setaffinity socket ioctl; do
    check "syscall filter allows $sc" filter_allows "$sc"
done
check "syscall filter denies reboot" not filter_allows reboot

# 4. reinstall keeps an edited config.
echo "# edited" >>"$dest/etc/hps/hpsd.toml"
"$root/hil/install.sh" DESTDIR="$dest" PREFIX="$prefix" >"$log" 2>&1
check "reinstall keeps the edited config" grep -qx '# edited' "$dest/etc/hps/hpsd.toml"
check "reinstall puts the shipped config as .new" cmp -s "$root/config/hpsd.toml" "$dest/etc/hps/hpsd.toml.new"

# 5. uninstall: only the configs remain.
"$root/hil/install.sh" --uninstall DESTDIR="$dest" PREFIX="$prefix" >"$log" 2>&1
left=$(cd "$dest" && find . -type f | sort | tr '\n' ' ')
check "uninstall leaves only the user's configs (left: $left)" \
    test "$left" = "./etc/hps/hpsd.toml ./etc/hps/lqg-quarter.toml ./etc/hps/plant.toml "

echo "systemd checks: $passed passed, $failed failed"
[ "$failed" -eq 0 ]
