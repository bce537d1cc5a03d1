#!/usr/bin/env bash
# Install (or uninstall) hpsd, the HIL plant and their systemd units.
#
#   hil/install.sh [--uninstall] [--destdir DIR] [--prefix DIR] [DESTDIR=DIR] [PREFIX=DIR]
#
# DESTDIR (default empty) is a staging root for packaging and tests; PREFIX
# (default /usr/local) is where the programs live at run time. DESTDIR and
# PREFIX may also come from the environment.
#
#   $DESTDIR$PREFIX/bin/{hpsd,hps-plant}           target/release (built if missing)
#   $DESTDIR/etc/systemd/system/{hpsd,hps-plant}.service   /usr/local -> PREFIX
#   $DESTDIR/etc/systemd/network/80-vcan0.{netdev,network}
#   $DESTDIR/etc/hps/{hpsd,plant,lqg-quarter}.toml an existing config is kept;
#                                                  the shipped one goes to .new
#                                                  (lqg-quarter.toml: the LQG
#                                                  gains hpsd.toml names)
#   $DESTDIR$PREFIX/share/hps/hps.dbc, share/hps/scenarios/*.toml
#   $DESTDIR$PREFIX/share/doc/hps/systemd.md
#
# --uninstall removes the programs, units, network files, data and docs it
# installs, and the .new configs; never the configs in /etc/hps themselves.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
DESTDIR=${DESTDIR:-}
PREFIX=${PREFIX:-/usr/local}
mode=install
while [ $# -gt 0 ]; do
    case $1 in
        --uninstall) mode=uninstall ;;
        --destdir) DESTDIR=$2; shift ;;
        --destdir=*) DESTDIR=${1#*=} ;;
        --prefix) PREFIX=$2; shift ;;
        --prefix=*) PREFIX=${1#*=} ;;
        DESTDIR=*) DESTDIR=${1#*=} ;;
        PREFIX=*) PREFIX=${1#*=} ;;
        -h|--help) sed -n '2,20p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) echo "install.sh: unknown argument $1" >&2; exit 2 ;;
    esac
    shift
done
case $PREFIX in
    /*) PREFIX=${PREFIX%/} ;;
    *) echo "install.sh: PREFIX must be an absolute path (got '$PREFIX')" >&2; exit 2 ;;
esac

bindir=$DESTDIR$PREFIX/bin
unitdir=$DESTDIR/etc/systemd/system
netdir=$DESTDIR/etc/systemd/network
confdir=$DESTDIR/etc/hps
sharedir=$DESTDIR$PREFIX/share/hps
docdir=$DESTDIR$PREFIX/share/doc/hps

bins=(hpsd hps-plant)
units=(hpsd.service hps-plant.service)
netfiles=(80-vcan0.netdev 80-vcan0.network)
configs=(hpsd.toml plant.toml lqg-quarter.toml)

say() { echo "install.sh: $*"; }

if [ "$mode" = uninstall ]; then
    for b in "${bins[@]}"; do rm -fv "$bindir/$b"; done
    for u in "${units[@]}"; do rm -fv "$unitdir/$u"; done
    for n in "${netfiles[@]}"; do rm -fv "$netdir/$n"; done
    for c in "${configs[@]}"; do rm -fv "$confdir/$c.new"; done
    rm -fv "$sharedir/hps.dbc" "$docdir/systemd.md"
    for s in "$root"/config/scenarios/*.toml; do rm -fv "$sharedir/scenarios/$(basename "$s")"; done
    # Directories only if this left them empty.
    for d in "$sharedir/scenarios" "$sharedir" "$docdir"; do
        if [ -d "$d" ]; then rmdir --ignore-fail-on-non-empty "$d"; fi
    done
    if [ -z "$DESTDIR" ] && command -v systemctl >/dev/null && [ -d /run/systemd/system ]; then
        systemctl daemon-reload
    fi
    say "uninstalled (configs in $confdir kept)"
    exit 0
fi

missing=()
for b in "${bins[@]}"; do
    [ -x "$root/target/release/$b" ] || missing+=("$b")
done
if [ ${#missing[@]} -gt 0 ]; then
    say "building ${missing[*]} (cargo build --release)"
    (cd "$root" && cargo build --release --quiet -p hps -p hps-hil --bin hpsd --bin hps-plant)
fi

install -d -m 0755 "$bindir" "$unitdir" "$netdir" "$confdir" "$sharedir/scenarios" "$docdir"
for b in "${bins[@]}"; do
    install -m 0755 "$root/target/release/$b" "$bindir/$b"
done
# The shipped units name /usr/local; point them at PREFIX.
for u in "${units[@]}"; do
    sed "s|/usr/local/|$PREFIX/|g" "$root/systemd/$u" >"$unitdir/$u.tmp"
    chmod 0644 "$unitdir/$u.tmp"
    mv -f "$unitdir/$u.tmp" "$unitdir/$u"
done
for n in "${netfiles[@]}"; do
    install -m 0644 "$root/systemd/$n" "$netdir/$n"
done
for c in "${configs[@]}"; do
    if [ -e "$confdir/$c" ]; then
        install -m 0644 "$root/config/$c" "$confdir/$c.new"
        say "kept $confdir/$c; the shipped one is $confdir/$c.new"
    else
        install -m 0644 "$root/config/$c" "$confdir/$c"
    fi
done
install -m 0644 "$root/config/hps.dbc" "$sharedir/hps.dbc"
install -m 0644 "$root"/config/scenarios/*.toml "$sharedir/scenarios/"
install -m 0644 "$root/systemd/README.md" "$docdir/systemd.md"
if [ -z "$DESTDIR" ] && command -v systemctl >/dev/null && [ -d /run/systemd/system ]; then
    systemctl daemon-reload
fi
say "installed under ${DESTDIR:-/} (PREFIX=$PREFIX)"
