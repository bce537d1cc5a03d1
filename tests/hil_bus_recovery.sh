#!/usr/bin/env bash
# HIL over SocketCAN in the VM: hpsd survives its interface going away.
#
#   tests/hil_bus_recovery.sh [OUT_DIR]     (default out/ci/bus-recovery)
#
# hpsd and hps-plant run offset-recovery (10 s) on vcan0; 3 s after the
# plant's first sensor frames (its start-up under TCG can take seconds), the guest
# runs `ip link set vcan0 down; sleep 1; ip link set vcan0 up`. From the
# candump log (marker 0x7FE just before the link goes down; the outage is the
# longest silence after it, ended by the first frame on the bus) this checks that hpsd's status went FailSafe with
# BUS_ERROR and then Active again within 120 ms of the link coming back (one
# reopen interval of 100 ms plus the resume frames), that Active valve
# commands resumed, and that hpsd exited 0 on SIGTERM and the plant 0 at the
# end of its scenario. Then, in the same run, SIGHUP
# reloads: an invalid config is refused (warning, hpsd runs on), a valid one
# with kp = 6.0 is applied by the cycle. Prints the recovery time: link
# up to the first Active status frame (and to the first Active valve command).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
share=${1:-$root/out/ci/bus-recovery}
rm -rf "$share"
mkdir -p "$share/in"
share=$(cd "$share" && pwd)

cargo build --release --quiet -p hps -p hps-hil
hil/vm/deps.sh
cp config/plant.toml config/hpsd.toml "$share/in/"
sed 's/^duration_s = .*/duration_s = 10.0/' config/scenarios/offset-recovery.toml \
    > "$share/in/offset-recovery.toml"
grep -q '^duration_s = 10.0$' "$share/in/offset-recovery.toml"

cat > "$share/guest.sh" <<'GUEST'
#!/bin/sh
set -u
# -D: candump keeps running while vcan0 is down. Log to tmpfs, copy at the end.
candump -L -D vcan0 > /tmp/candump.log 2> /share/candump.err &
dump=$!
hpsd --config /share/in/hpsd.toml --interface vcan0 --rt-priority 50 2> /share/hpsd.log &
hpsd=$!
sleep 0.3
hps-plant --config /share/in/plant.toml --interface vcan0 --out /share/plant \
    --rt-priority 49 /share/in/offset-recovery.toml 2> /share/plant.log &
plant=$!
# Wait for the plant's sensor frames to flow, then 3 s of closed loop.
timeout 60 candump -n 10 vcan0,100:7FF > /dev/null
sleep 3
cansend vcan0 7FE#00
ip link set vcan0 down
sleep 1
ip link set vcan0 up
sleep 2
cfg=/share/in/hpsd.toml
cp "$cfg" /tmp/hpsd.good
echo 'bogus_key = 1' >> "$cfg"
kill -HUP "$hpsd"
sleep 0.5
sed 's/^kp = .*/kp = 6.0/' /tmp/hpsd.good > "$cfg"
kill -HUP "$hpsd"
plant_rc=0
wait "$plant" || plant_rc=$?
kill -TERM "$hpsd"
hpsd_rc=0
wait "$hpsd" || hpsd_rc=$?
sleep 0.2
kill "$dump" 2>/dev/null
wait "$dump" 2>/dev/null
cp /tmp/candump.log /share/candump.log
echo "$hpsd_rc" > /share/hpsd.rc
echo "$plant_rc" > /share/plant.rc
exit 0
GUEST

hil/vm/run-vm.sh --share "$share" --timeout 300 \
    --bin target/release/hpsd --bin target/release/hps-plant

python3 - "$share" <<'PY'
import sys, pathlib
d = pathlib.Path(sys.argv[1])
fail = []
# One reopen interval of hpsd (100 ms) plus the resume frames and a margin.
RECOVERY_LIMIT_S = 0.12
def check(ok, what):
    print(("  ok    " if ok else "  FAIL  ") + what)
    if not ok:
        fail.append(what)

hpsd_rc = (d / "hpsd.rc").read_text().strip()
check(hpsd_rc == "0", f"hpsd exited {hpsd_rc} on SIGTERM")
plant_rc = (d / "plant.rc").read_text().strip()
check(plant_rc == "0", f"hps-plant exited {plant_rc} at the end of its scenario")
log = (d / "hpsd.log").read_text()
check(log.count("CAN bus lost") == 1, "hpsd logged the loss once")
check(log.count("CAN bus back") == 1, "hpsd logged the recovery once")
check("panicked" not in log, "hpsd did not panic")
check("configuration refused" in log, "SIGHUP with an invalid config: refused")
check("configuration applied kp=6.0" in log, "SIGHUP with kp = 6.0: applied by the cycle")

marker = None
frames, status, valve = [], [], []
for line in (d / "candump.log").read_text().splitlines():
    parts = line.split()
    if len(parts) != 3 or "#" not in parts[2]:
        continue
    t = float(parts[0].strip("()"))
    ident, data = parts[2].split("#", 1)
    ident = int(ident, 16)
    b = bytes.fromhex(data) if data and not data.startswith("R") else b""
    frames.append(t)
    if ident == 0x7FE and marker is None:
        marker = t
    elif ident == 0x300 and len(b) == 8:
        status.append((t, b[0] & 7, bool(b[1] & (1 << 5))))
    elif ident == 0x0A0 and len(b) == 8:
        valve.append((t, b[2] & 3))
check(marker is not None, "link-down marker in the log")
if marker is None:
    sys.exit(1)
# The outage: the longest silence on the bus after the marker.
after_marker = [t for t in frames if t >= marker]
gap, down, up = max((b - a, a, b) for a, b in zip(after_marker, after_marker[1:]))
check(gap >= 0.9, f"the bus was silent for {1e3 * gap:.0f} ms (link down for 1 s)")
ACTIVE, FAILSAFE = 1, 2
check(any(s[1] == ACTIVE for s in status if s[0] < down), "Active before the outage")
after = [s for s in status if s[0] > up]
check(bool(after) and after[0][1] == FAILSAFE and after[0][2],
      "first status after the outage: FailSafe with BUS_ERROR")
first_active = next((s for s in after if s[1] == ACTIVE), None)
check(first_active is not None, "status FailSafe -> Active after the outage")
first_cmd = next((v for v in valve if v[0] > up and v[1] == 1), None)
check(first_cmd is not None, "Active valve commands resumed")
if first_active and first_cmd:
    n_cmd = sum(1 for v in valve if v[0] > first_cmd[0] and v[1] == 1)
    check(n_cmd > 1000, f"{n_cmd} Active valve commands after recovery")
    # hpsd tries to reopen every 100 ms; then 3 valid sensor frames resume it.
    rec = first_active[0] - up
    check(rec <= RECOVERY_LIMIT_S,
          f"recovery: link up -> first Active status {1e3 * rec:.1f} ms (limit {1e3 * RECOVERY_LIMIT_S:.0f} ms), "
          f"-> first Active valve command {1e3 * (first_cmd[0] - up):.1f} ms "
          f"(bus silent {1e3 * gap:.0f} ms)")
sys.exit(1 if fail else 0)
PY
