#!/bin/sh
# The guest half of tests/systemd_vm.sh: runs as hps-vm-guest.service (root)
# in the Debian userland booted with systemd as PID 1, where hil/install.sh
# installed the project and `systemctl enable hpsd` enabled it. It drives
# the units and saves what it sees to /share/results; the host judges it
# (tests/systemd_vm_checks.py). Steps:
#
#   boot      system state, vcan0 (from 80-vcan0.netdev), hpsd as booted:
#             properties, /proc status, threads' scheduling, limits
#   loop      hps-plant.service runs its scenario; candump of the bus
#   freeze    the cycle thread alone stopped (hps-freeze, ptrace): the
#             watchdog must restart hpsd
#   sigstop   the whole process stopped (SIGSTOP): the same
#   sigterm   with the plant running, `systemctl stop hpsd`: neutral on the
#             bus before exit; candump of it
#   journal   journalctl -u hpsd as JSON, the whole boot's journal
set -u
R=/share/results
mkdir -p "$R"
PATH=/share/bin:$PATH
props=Id,Type,ActiveState,SubState,Result,MainPID,NRestarts,ExecMainStartTimestampMonotonic,ActiveEnterTimestampMonotonic,WatchdogUSec,WatchdogTimestampMonotonic,StatusText,ExecMainCode,ExecMainStatus,User,DynamicUser

say() { echo "systemd-vm: $*"; }
show() { systemctl show "$1" -p "$props" >"$R/$2.props"; }
prop() { systemctl show "$1" -p "$2" --value; }
uptime_us() { awk '{ printf "%d\n", $1 * 1000000 }' /proc/uptime; }
# wait_for UNIT NRESTARTS SECONDS: until UNIT is active (running) after
# NRESTARTS automatic restarts, or SECONDS pass.
wait_for() {
    n=0
    while [ "$n" -lt $(($3 * 10)) ]; do
        if [ "$(prop "$1" NRestarts)" = "$2" ] && [ "$(prop "$1" SubState)" = running ] &&
            [ "$(prop "$1" ActiveState)" = active ]; then
            return 0
        fi
        sleep 0.1
        n=$((n + 1))
    done
    return 1
}

say "boot"
systemctl is-system-running --wait >"$R/system-state" 2>&1
systemctl list-units --failed --no-legend --plain >"$R/failed-units" 2>&1
systemd-analyze >"$R/analyze.txt" 2>&1
systemctl show -p KernelTimestampMonotonic,UserspaceTimestampMonotonic,FinishTimestampMonotonic >"$R/manager.props"
ip -d -j link show vcan0 >"$R/vcan0.json" 2>&1
networkctl status vcan0 --no-pager >"$R/vcan0-networkctl.txt" 2>&1
show hpsd boot
pid=$(prop hpsd MainPID)
cat "/proc/$pid/status" >"$R/hpsd-proc-status.txt"
cat "/proc/$pid/limits" >"$R/hpsd-limits.txt"
for t in /proc/"$pid"/task/*; do
    tid=${t##*/}
    echo "$tid $(cat "$t/comm") $(chrt -p "$tid" | tr '\n' ' ')"
done >"$R/hpsd-threads.txt"
getent passwd "$(awk '/^Uid:/ { print $2 }' "/proc/$pid/status")" >"$R/hpsd-passwd.txt" 2>&1

say "loop: hps-plant.service with hpsd"
candump -L vcan0 >"$R/candump-loop.log" &
cd_pid=$!
systemctl start hps-plant.service
sleep 2
show hps-plant plant-running
plant_pid=$(prop hps-plant MainPID)
grep '^Uid:' "/proc/$plant_pid/status" >"$R/plant-uid.txt" 2>&1
n=0
while [ "$(prop hps-plant ActiveState)" = active ] && [ $n -lt 600 ]; do
    sleep 0.1
    n=$((n + 1))
done
show hps-plant plant-end
sleep 0.2
kill "$cd_pid"
wait "$cd_pid" 2>/dev/null

say "freeze: the cycle thread of hpsd ($pid) stopped"
show hpsd freeze-before
hps-freeze --pid "$pid" --thread hpsd-cycle --seconds 20 >"$R/freeze.json" 2>"$R/freeze.err" &
fz_pid=$!
# Still frozen and alive: when did systemd get the last ping?
sleep 0.6
show hpsd freeze-during
wait "$fz_pid"
echo $? >"$R/freeze.rc"
wait_for hpsd 1 30
show hpsd freeze-after

say "sigstop: the whole of hpsd stopped"
pid=$(prop hpsd MainPID)
uptime_us >"$R/sigstop.uptime_us"
kill -STOP "$pid"
sleep 0.6
show hpsd sigstop-during
wait_for hpsd 2 30
show hpsd sigstop-after

say "sigterm: systemctl stop hpsd while the loop runs"
candump -L vcan0 >"$R/candump-stop.log" &
cd_pid=$!
systemctl start hps-plant.service
sleep 2
uptime_us >"$R/sigterm.uptime_us"
systemctl stop hpsd.service
sleep 0.3
kill "$cd_pid"
wait "$cd_pid" 2>/dev/null
show hpsd stop
systemctl stop hps-plant.service

say "journal"
journalctl -u hpsd.service -o json --no-pager >"$R/hpsd-journal.json" 2>&1
journalctl -b -o short-monotonic --no-pager >"$R/journal.txt" 2>&1
say "done"
exit 0
