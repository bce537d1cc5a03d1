#!/usr/bin/env bash
# hps-tune sharded on a real single-node Slurm: installs slurm-wlm and munge
# if missing (the .debs cached under ${HPS_CACHE:-~/.cache/hps}/apt), starts
# munged, slurmctld and slurmd on this host (config in a temp dir), runs the
# quick plan unsharded, then as a 2-task job array (sbatch --wait) with the
# merge as a dependent job, and checks the merged result is byte for byte
# the unsharded one; the same again through hil/slurm/submit.sh; then runs
# `hps-tune check` on the merged result. The daemons this
# script started are stopped by pid at exit.
#
# If Slurm cannot be installed or started, the script fails with the reason
# and the daemons' logs: it never skips. Needs root.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
t_start=$SECONDS
say() { echo "slurm_tune: $*"; }
fail() {
    echo "slurm_tune: FAIL: $*" >&2
    exit 1
}
[ "$(id -u)" -eq 0 ] || fail "needs root (installs slurm-wlm and munge, runs munged, slurmctld and slurmd)"

plan=config/tune/skyhook-quick.toml
cache=${HPS_CACHE:-$HOME/.cache/hps}/apt

# --- install -------------------------------------------------------------
if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null ||
    ! command -v munged >/dev/null || ! command -v sbatch >/dev/null; then
    say "installing slurm-wlm and munge (.debs cached in $cache)"
    mkdir -p "$cache/partial"
    apt_log=$(mktemp /tmp/hps-slurm-apt.XXXXXX.log)
    apt_install() {
        DEBIAN_FRONTEND=noninteractive apt-get -o Dir::Cache::archives="$cache" \
            -o APT::Sandbox::User=root install -y -qq --no-install-recommends \
            slurm-wlm munge >>"$apt_log" 2>&1
    }
    # A fresh machine may have no package lists yet: update, then try again.
    if ! apt_install; then
        DEBIAN_FRONTEND=noninteractive apt-get update -qq >>"$apt_log" 2>&1 ||
            { tail -n 20 "$apt_log" >&2; fail "apt-get update failed: cannot install slurm-wlm and munge"; }
        apt_install || { tail -n 20 "$apt_log" >&2; fail "apt-get install slurm-wlm munge failed"; }
    fi
    rm -f "$apt_log"
    say "installed in $((SECONDS - t_start)) s"
fi
for cmd in slurmctld slurmd munged munge unmunge sbatch sinfo setpriv; do
    command -v "$cmd" >/dev/null || fail "$cmd not found after installing slurm-wlm and munge"
done
say "$(slurmctld -V), munge $(munged -V 2>&1 | head -1)"

# --- build ---------------------------------------------------------------
cargo build --release --quiet -p hps-hil --bin hps-tune
tune=${CARGO_TARGET_DIR:-$root/target}/release/hps-tune
[ -x "$tune" ] || fail "no $tune after cargo build"

# --- daemons -------------------------------------------------------------
tmp=$(mktemp -d /tmp/hps-slurm.XXXXXX)
chmod 755 "$tmp"
pids=()
cleanup() {
    local rc=$?
    for pid in "${pids[@]}"; do
        kill "$pid" 2>/dev/null || true
    done
    for pid in "${pids[@]}"; do
        for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
        kill -9 "$pid" 2>/dev/null || true
    done
    if [ "$rc" -ne 0 ]; then
        say "work directory kept: $tmp"
    else
        rm -rf "$tmp"
    fi
    exit "$rc"
}
trap cleanup EXIT
logs() {
    for f in "$tmp"/munged.out "$tmp"/slurmctld.log "$tmp"/slurmd.log "$@"; do
        [ -f "$f" ] || continue
        echo "----- $f (last 40 lines)" >&2
        tail -n 40 "$f" >&2
    done
}
# die MESSAGE [MORE_LOG_FILES...]: fail with the reason and the logs.
die() {
    echo "slurm_tune: FAIL: $1" >&2
    shift
    logs "$@"
    exit 1
}

# munge: the key, its directories, and munged as the munge user.
id munge >/dev/null 2>&1 || die "no munge user (the munge package creates it)"
install -d -o munge -g munge -m 0700 /etc/munge
install -d -o munge -g munge -m 0700 /var/lib/munge /var/log/munge
install -d -o munge -g munge -m 0755 /run/munge
if [ ! -s /etc/munge/munge.key ]; then
    dd if=/dev/urandom bs=1 count=1024 of=/etc/munge/munge.key status=none
fi
chown munge:munge /etc/munge/munge.key
chmod 0400 /etc/munge/munge.key
if munge -n 2>/dev/null | unmunge 2>/dev/null | grep -q 'STATUS: *Success'; then
    say "munged already running; using it"
else
    touch "$tmp/munged.log"
    chown munge:munge "$tmp/munged.log"
    # munged -F: foreground; setpriv execs it as munge, so $! is its pid.
    setpriv --reuid=munge --regid=munge --init-groups \
        munged -F --log-file="$tmp/munged.log" >"$tmp/munged.out" 2>&1 &
    pids+=($!)
    for _ in $(seq 50); do
        munge -n 2>/dev/null | unmunge 2>/dev/null | grep -q 'STATUS: *Success' && break
        sleep 0.1
    done
fi
munge -n | unmunge | grep -q 'STATUS: *Success' ||
    die "munge -n | unmunge does not say STATUS: Success: $(munge -n 2>&1 | unmunge 2>&1 | head -3)"
say "munge ok"

host=$(hostname -s)
cpus=$(nproc)
mkdir -p "$tmp/state" "$tmp/spool"
cat >"$tmp/slurm.conf" <<CONF
ClusterName=hps-test
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
MpiDefault=none
StateSaveLocation=$tmp/state
SlurmdSpoolDir=$tmp/spool
SlurmctldPidFile=$tmp/slurmctld.pid
SlurmdPidFile=$tmp/slurmd.pid
SlurmctldLogFile=$tmp/slurmctld.log
SlurmdLogFile=$tmp/slurmd.log
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus State=UNKNOWN
PartitionName=main Nodes=ALL Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF=$tmp/slurm.conf
if pgrep -x slurmctld >/dev/null || pgrep -x slurmd >/dev/null; then
    die "a slurmctld or slurmd is already running on this host (pids $(pgrep -x 'slurmctld|slurmd' | tr '\n' ' ')); stop it first"
fi
declare -A daemon
slurmctld -D -i -f "$SLURM_CONF" >"$tmp/slurmctld.out" 2>&1 &
pids+=($!)
daemon[$!]=slurmctld
slurmd -D -f "$SLURM_CONF" >"$tmp/slurmd.out" 2>&1 &
pids+=($!)
daemon[$!]=slurmd
t0=$SECONDS
state=
while :; do
    state=$(sinfo -h -N -o '%T' 2>/dev/null | head -1 || true)
    [ "$state" = idle ] && break
    for pid in "${!daemon[@]}"; do
        kill -0 "$pid" 2>/dev/null ||
            die "${daemon[$pid]} (pid $pid) exited before the node came up" "$tmp/slurmctld.out" "$tmp/slurmd.out"
    done
    [ $((SECONDS - t0)) -lt 60 ] ||
        die "node $host not idle after 60 s (sinfo says '${state:-nothing}')" "$tmp/slurmctld.out" "$tmp/slurmd.out"
    sleep 1
done
say "Slurm up in $((SECONDS - t0)) s: node $host idle, $cpus CPUs"

# --- unsharded, then the array and the dependent merge ----------------------
"$tune" run "$plan" --out "$tmp/unsharded" >"$tmp/unsharded.log" 2>&1 ||
    { cat "$tmp/unsharded.log" >&2; die "unsharded hps-tune run failed"; }
export HPS_TUNE=$tune
array=$(sbatch --parsable --wait --array=0-1 --cpus-per-task=1 \
    --output="$tmp/shard-%A_%a.out" hil/slurm/hps-tune-array.sbatch "$plan" "$tmp/sharded") ||
    die "the 2-task array failed (job ${array:-?})" "$tmp"/shard-*.out
array=${array%%;*}
say "array job $array done"
for k in 0 1; do
    [ -f "$tmp/shard-${array}_$k.out" ] || die "no log of array task $k"
    grep -q "task $k/2 of job $array" "$tmp/shard-${array}_$k.out" ||
        die "array task $k did not run as shard $k/2" "$tmp/shard-${array}_$k.out"
    grep -q "\"count\": 2" "$tmp/sharded/shard-$k/shard.json" || die "shard-$k/shard.json is not a shard of 2"
done
merge=$(sbatch --parsable --wait --dependency="afterok:$array" \
    --output="$tmp/merge-%j.out" hil/slurm/hps-tune-merge.sbatch "$tmp/sharded") ||
    die "the merge job failed" "$tmp"/merge-*.out
say "merge job ${merge%%;*} done"
for f in result.json candidates.csv pareto.svg; do
    if ! cmp -s "$tmp/unsharded/$f" "$tmp/sharded/merged/$f"; then
        diff -u "$tmp/unsharded/$f" "$tmp/sharded/merged/$f" | head -40 >&2 || true
        die "merged $f differs from the unsharded run's"
    fi
done
say "merged result == unsharded result, byte for byte (result.json, candidates.csv, pareto.svg)"
# The same through hil/slurm/submit.sh (array and dependent merge in one go).
hil/slurm/submit.sh "$plan" "$tmp/submitted" 2 --cpus-per-task=1 --wait >"$tmp/submit.out" 2>&1 ||
    die "hil/slurm/submit.sh failed" "$tmp/submit.out" "$tmp"/submitted/logs/*
cmp -s "$tmp/unsharded/result.json" "$tmp/submitted/merged/result.json" ||
    die "hil/slurm/submit.sh's merged result.json differs from the unsharded run's" "$tmp/submit.out"
say "hil/slurm/submit.sh: $(tail -n 1 "$tmp/submit.out"); merged result == unsharded result"
"$tune" check "$plan" "$tmp/sharded/merged/result.json" --out "$tmp/check" ||
    die "hps-tune check failed on the merged result"
say "ok in $((SECONDS - t_start)) s"
