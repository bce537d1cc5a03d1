#!/usr/bin/env python3
"""Judge the systemd VM test (tests/systemd_vm.sh) from the guest's results.

  systemd_vm_checks.py RESULTS --dbc hps.dbc [--kernel rt|stock] [--json OUT]

RESULTS is what tests/systemd_vm_guest.sh saved. Prints every check and the
figures (boot to READY, watchdog restart times), writes them to OUT, and
exits nonzero when a check fails.
"""
import argparse
import json
import re
import sys

import cantools

failures = []
figures = {}

WATCHDOG_S = 2.0  # hpsd.service WatchdogSec
RESTART_S = 1.0  # hpsd.service RestartSec
POLL_S = 0.1  # hpsd looks at the cycle's heartbeat every 0.1 s (rt/notify.rs)
PING_S = WATCHDOG_S / 2 + POLL_S  # it pings every half interval, on a poll
SD_EVENT_ACCURACY_S = 0.25  # systemd's event loop may defer a timer this long
# On top of WatchdogSec: a last ping up to one poll into the stall, systemd's
# timer accuracy, and 0.15 s for the kill to be logged.
MARGIN_S = POLL_S + SD_EVENT_ACCURACY_S + 0.15
RT_LATE_MAX_US = 200.0  # PREEMPT_RT: the cycle's worst wake-up lateness (measured 11 us)
STATES = {0: "Init", 1: "Active", 2: "FailSafe", 3: "Stopping"}


def check(ok, what):
    print(("  ok    " if ok else "  FAIL  ") + what)
    if not ok:
        failures.append(what)
    return ok


def read(path, default=None):
    try:
        with open(path) as f:
            return f.read()
    except OSError:
        if default is None:
            failures.append(f"missing {path}")
            print(f"  FAIL  missing {path}")
            return ""
        return default


def props(results, name):
    out = {}
    for line in read(f"{results}/{name}.props").splitlines():
        k, _, v = line.partition("=")
        out[k] = v
    return out


def mono_s(p, key):
    v = p.get(key, "")
    return int(v) / 1e6 if v.isdigit() and int(v) > 0 else None


def candump(path, db):
    """(t_s, message name, decoded signals) of every frame of a candump -L log."""
    frames = []
    for line in read(path).splitlines():
        m = re.match(r"\((\d+\.\d+)\)\s+\S+\s+([0-9A-Fa-f]+)#([0-9A-Fa-f]*)$", line.strip())
        if not m:
            continue
        t, fid, data = float(m.group(1)), int(m.group(2), 16), bytes.fromhex(m.group(3))
        try:
            msg = db.get_message_by_frame_id(fid)
            frames.append((t, msg.name, msg.decode(data, decode_choices=False)))
        except (KeyError, ValueError, cantools.database.errors.DecodeError):
            frames.append((t, f"0x{fid:x}", None))
    return frames


def journal(results):
    entries = []
    for line in read(f"{results}/hpsd-journal.json").splitlines():
        try:
            entries.append(json.loads(line))
        except json.JSONDecodeError:
            pass
    return entries


def journal_mono(entries, pattern, after_s=0.0):
    """Monotonic time (s) of the first entry after after_s whose MESSAGE matches."""
    for e in entries:
        t = int(e.get("__MONOTONIC_TIMESTAMP", 0)) / 1e6
        if t > after_s and re.search(pattern, str(e.get("MESSAGE", ""))):
            return t
    return None


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("results")
    ap.add_argument("--dbc", required=True)
    ap.add_argument("--kernel", choices=("rt", "stock"), default="rt")
    ap.add_argument("--json")
    a = ap.parse_args()
    r = a.results
    db = cantools.database.load_file(a.dbc)

    print("boot")
    state = read(f"{r}/system-state").strip()
    failed = read(f"{r}/failed-units", "").strip()
    check(state == "running", f"system state {state!r} (failed units: {failed or 'none'})")
    boot_log = read(f"{r}/journal.txt")
    m = re.search(r"kernel: Linux version (\S+) .*? #\d+ SMP (PREEMPT\w*)", boot_log)
    version, preempt = (m.group(1), m.group(2)) if m else (None, None)
    figures["kernel"] = f"{version} {preempt}"
    want = "PREEMPT_RT" if a.kernel == "rt" else "PREEMPT_DYNAMIC"
    check(preempt == want, f"guest kernel {version}, {preempt} (asked for {a.kernel}: {want})")
    mgr = props(r, "manager")
    figures["userspace_start_s"] = mono_s(mgr, "UserspaceTimestampMonotonic")
    figures["boot_finished_s"] = mono_s(mgr, "FinishTimestampMonotonic")

    print("vcan0 from the netdev")
    try:
        link = json.loads(read(f"{r}/vcan0.json"))[0]
    except (json.JSONDecodeError, IndexError):
        link = {}
    kind = link.get("linkinfo", {}).get("info_kind")
    check(kind == "vcan", f"vcan0 exists, kind {kind}")
    check("UP" in link.get("flags", []), f"vcan0 is up (flags {link.get('flags')})")
    check(link.get("mtu") == 72, f"vcan0 has the CAN FD MTU 72 from the netdev (mtu {link.get('mtu')})")
    # networkctl (systemd 252) names the .network but not the .netdev; the
    # netdev's creation is in networkd's log. Nothing else in the image
    # creates vcan0.
    check(re.search(r"systemd-networkd\[\d+\]: vcan0: netdev ready", boot_log) is not None,
          "systemd-networkd created vcan0 ('vcan0: netdev ready')")
    nc = read(f"{r}/vcan0-networkctl.txt")
    check(re.search(r"Network File: /etc/systemd/network/80-vcan0.network", nc) is not None,
          "networkd configures vcan0 with 80-vcan0.network")

    print("hpsd.service at boot")
    boot = props(r, "boot")
    check(boot.get("Type") == "notify", f"Type={boot.get('Type')}")
    check((boot.get("ActiveState"), boot.get("SubState")) == ("active", "running"),
          f"hpsd {boot.get('ActiveState')} ({boot.get('SubState')})")
    check(boot.get("NRestarts") == "0", f"no restart at boot (NRestarts={boot.get('NRestarts')})")
    start, ready = mono_s(boot, "ExecMainStartTimestampMonotonic"), mono_s(boot, "ActiveEnterTimestampMonotonic")
    if check(start is not None and ready is not None and ready > start,
             "active only after READY=1 (ActiveEnter after ExecMainStart)"):
        figures["boot_to_ready_s"] = ready
        figures["start_to_ready_ms"] = 1e3 * (ready - start)
        print(f"  info  hpsd READY {ready:.3f} s after the kernel started, "
              f"{figures['start_to_ready_ms']:.1f} ms after its ExecStart")
    check(boot.get("WatchdogUSec") == "2s", f"WatchdogUSec={boot.get('WatchdogUSec')}")
    ping = mono_s(boot, "WatchdogTimestampMonotonic")
    check(ping is not None and ready is not None and ping >= ready, "WATCHDOG=1 pings received")
    check(boot.get("StatusText") in STATES.values(), f"STATUS= the supervisor state ({boot.get('StatusText')!r})")

    print("unprivileged, sandboxed, real time")
    st = read(f"{r}/hpsd-proc-status.txt")
    field = dict(line.split(":", 1) for line in st.splitlines() if ":" in line)
    uids = field.get("Uid", "0").split()
    check(all(u.isdigit() and 61184 <= int(u) <= 65519 for u in uids),
          f"runs as a dynamic user, uid {uids} (61184..65519)")
    pw = read(f"{r}/hpsd-passwd.txt").strip()
    check(pw.startswith("hpsd:"), f"user name hpsd ({pw!r})")
    for cap in ("CapInh", "CapPrm", "CapEff", "CapBnd", "CapAmb"):
        check(int(field.get(cap, "1").strip(), 16) == 0, f"{cap} empty ({field.get(cap, '?').strip()})")
    check(field.get("NoNewPrivs", "").strip() == "1", "NoNewPrivs")
    check(field.get("Seccomp", "").strip() == "2", "seccomp filter on (Seccomp: 2)")
    vmlck = int(field.get("VmLck", "0 kB").split()[0])
    check(vmlck > 0, f"memory locked (mlockall): VmLck {vmlck} kB")
    threads = read(f"{r}/hpsd-threads.txt").splitlines()
    cyc = [t for t in threads if " hpsd-cycle " in t]
    check(len(cyc) == 1 and "SCHED_FIFO" in cyc[0] and re.search(r"priority: 50\b", cyc[0]),
          f"cycle thread at SCHED_FIFO 50 ({cyc[0].split(' ', 2)[2] if cyc else 'no hpsd-cycle thread'})")
    others = [t for t in threads if " hpsd-cycle " not in t]
    check(others and all("SCHED_OTHER" in t for t in others), f"{len(others)} other threads at SCHED_OTHER")
    limits = read(f"{r}/hpsd-limits.txt")
    check(re.search(r"Max realtime priority\s+90\s+90", limits) is not None, "RLIMIT_RTPRIO 90 (LimitRTPRIO)")

    print("the loop: hps-plant.service and hpsd on vcan0")
    pr, pe = props(r, "plant-running"), props(r, "plant-end")
    check((pr.get("ActiveState"), pr.get("SubState")) == ("active", "running"), "hps-plant.service running")
    puid = read(f"{r}/plant-uid.txt").split()[1:2]
    check(puid and puid[0].isdigit() and int(puid[0]) >= 61184, f"hps-plant as a dynamic user (uid {puid})")
    check(pe.get("Result") == "success" and pe.get("ExecMainStatus") == "0",
          f"hps-plant finished its scenario (Result={pe.get('Result')}, status {pe.get('ExecMainStatus')})")
    loop = candump(f"{r}/candump-loop.log", db)
    sens = [t for t, n, _ in loop if n == "CornerSensors0"]
    valve = [(t, s) for t, n, s in loop if n == "ValveCommand0"]
    active = [(t, s) for t, s in valve if s and s["Mode"] == 1 and abs(s["SpoolCmd"]) > 1e-3]
    span = (sens[-1] - sens[0]) if len(sens) > 1 else 0.0
    in_span = [t for t, _ in valve if sens and sens[0] <= t <= sens[-1]]
    rate = len(in_span) / span if span > 0 else 0.0
    figures["loop_valve_rate_hz"] = rate
    check(span >= 5.0, f"plant on the bus for {span:.2f} s")
    check(rate >= 970.0, f"ValveCommand0 at {rate:.1f} Hz while the plant ran (>= 970)")
    check(len(active) >= 100, f"{len(active)} active, non-zero valve commands (closed loop)")
    st_frames = [s for _, n, s in loop if n == "ControllerStatus" and s]
    check(any(s["State"] == 1 for s in st_frames), "ControllerStatus reports Active")
    # The plant under systemd is an ordinary process: its frames can come
    # late and bunched, and none may be taken for bad data.
    bad = sum(1 for s in st_frames if s["FaultSensorInvalid"] or s["FaultE2E"])
    check(bad == 0, f"no sensor frame rejected during the loop ({bad} status frames with "
          f"FaultSensorInvalid or FaultE2E of {len(st_frames)})")

    entries = journal(r)

    print("watchdog: the cycle thread stopped (ptrace)")
    fz = {}
    try:
        fz = json.loads(read(f"{r}/freeze.json") or "{}")
    except json.JSONDecodeError:
        pass
    check(read(f"{r}/freeze.rc").strip() == "0", f"hps-freeze ran ({read(f'{r}/freeze.err', '').strip() or 'ok'})")
    check(fz.get("ended") is True, "the stopped cycle ended with the service (killed, not released)")
    after = props(r, "freeze-after")
    t_f = fz.get("stopped_monotonic_us", 0) / 1e6
    watchdog_restart(entries, after, props(r, "freeze-during"), t_f, "freeze", expect_restarts="1")

    print("watchdog: the whole process stopped (SIGSTOP)")
    t_s = int(read(f"{r}/sigstop.uptime_us").strip() or 0) / 1e6
    watchdog_restart(entries, props(r, "sigstop-after"), props(r, "sigstop-during"), t_s, "sigstop",
                     expect_restarts="2")

    print("SIGTERM: neutral before exit")
    stop = props(r, "stop")
    check(stop.get("Result") == "success" and stop.get("ExecMainStatus") == "0",
          f"hpsd stopped cleanly (Result={stop.get('Result')}, exit status {stop.get('ExecMainStatus')})")
    frames = candump(f"{r}/candump-stop.log", db)
    valve = [(t, s) for t, n, s in frames if n == "ValveCommand0" and s]
    act = [i for i, (_, s) in enumerate(valve) if s["Mode"] == 1]
    check(bool(act), f"hpsd was driving the valve before the stop ({len(act)} active commands)")
    if valve:
        t_last, last = valve[-1]
        check(last["Mode"] == 0 and last["SpoolCmd"] == 0.0,
              f"the last valve command is neutral (mode {last['Mode']}, spool {last['SpoolCmd']})")
        tail = valve[act[-1] + 1:] if act else []
        check(len(tail) >= 1 and all(s["Mode"] == 0 and s["SpoolCmd"] == 0.0 for _, s in tail),
              f"{len(tail)} neutral command(s) after the last active one, none active after")
        later = [t for t, n, _ in frames if n.startswith("ValveCommand") and t > t_last]
        check(not later, "no valve command after it")
    sts = [s for _, n, s in frames if n == "ControllerStatus" and s]
    check(bool(sts) and sts[-1]["State"] == 3, f"the last status frame says Stopping ({STATES.get(sts[-1]['State']) if sts else None})")
    t_term = journal_mono(entries, r"^stopping$")
    t_done = journal_mono(entries, r"hpsd stopped; valve neutral")
    check(t_term is not None and t_done is not None and t_done >= t_term,
          "journal: 'stopping' (SIGTERM) then 'hpsd stopped; valve neutral'")
    if t_term and t_done:
        figures["sigterm_to_stopped_ms"] = 1e3 * (t_done - t_term)

    print("journalctl -u hpsd: the structured log")
    start_e = [e for e in entries if e.get("MESSAGE") == "hpsd starting"]
    check(len(start_e) == 3, f"'hpsd starting' once per start (3 starts: boot and two restarts), got {len(start_e)}")
    if start_e:
        e = start_e[0]
        check(e.get("INTERFACE") == "vcan0" and e.get("KP") == "4.6" and e.get("RATE_HZ") == "1000.0",
              f"fields as journal fields: INTERFACE={e.get('INTERFACE')} KP={e.get('KP')} RATE_HZ={e.get('RATE_HZ')}")
        check(e.get("_UID") == uids[0] if uids else False, f"_UID {e.get('_UID')} is the service's user")
        check("PRIORITY" in e and "CODE_FILE" in e and "TARGET" in e,
              f"PRIORITY, CODE_FILE, TARGET present ({e.get('PRIORITY')}, {e.get('CODE_FILE')}, {e.get('TARGET')})")
    final = [e for e in entries if e.get("MESSAGE") == "neutral sent"]
    if check(len(final) == 1 and "CYCLES" in final[0] and "LATE_MAX_US" in final[0],
             "the closing cycle summary ('neutral sent') with its fields"):
        e = final[0]
        cycles, overruns = int(e["CYCLES"]), int(e["OVERRUNS"])
        figures["last_run_cycles"] = cycles
        figures["last_run_overruns"] = overruns
        figures["last_run_late_p99_us"] = float(e["LATE_P99_US"])
        figures["last_run_late_max_us"] = float(e["LATE_MAX_US"])
        late = f"wake-up lateness p99 {e['LATE_P99_US']} us, max {e['LATE_MAX_US']} us"
        if a.kernel == "rt":
            check(overruns == 0 and float(e["LATE_MAX_US"]) <= RT_LATE_MAX_US,
                  f"PREEMPT_RT: {overruns} overruns in {cycles} cycles (0), {late} (<= {RT_LATE_MAX_US:.0f} us)")
        else:
            check(overruns <= 0.001 * cycles,
                  f"stock kernel: {overruns} overruns in {cycles} cycles (<= 0.1 %), {late}")
    overrun_latches = [e for e in entries if e.get("MESSAGE") == "fault latched" and e.get("FAULT") == "FaultOverrun"]
    figures["overrun_latches_all_runs"] = len(overrun_latches)
    if a.kernel == "rt":
        check(not overrun_latches, f"PREEMPT_RT: no overrun in any of hpsd's three runs "
              f"({len(overrun_latches)} FaultOverrun latched)")
    latched = [e for e in entries if e.get("MESSAGE") == "fault latched"]
    # A start no longer latches FaultSensorTimeout (Init until the first
    # frames, [supervisor] startup_grace_s), so a run may latch nothing; the
    # latches there are (the plant stopping, a late plant) must carry both.
    check(all("FAULT" in e and "REASON" in e for e in latched),
          f"fault latches with FAULT and REASON fields ({len(latched)})")
    boot_timeouts = [e for e in latched if e.get("FAULT") == "FaultSensorTimeout"
                     and e.get("REASON", "").startswith("SensorAge(None")]
    if boot_timeouts:
        print(f"  info  {len(boot_timeouts)} FaultSensorTimeout latched before any sensor frame "
              f"(the plant came later than the start-up grace)")

    if a.json:
        with open(a.json, "w") as f:
            json.dump({"figures": figures, "failures": failures}, f, indent=2)
    print("figures:", json.dumps(figures))
    print(f"systemd VM checks: {'FAILED ' + str(len(failures)) if failures else 'all passed'}")
    return 1 if failures else 0


def watchdog_restart(entries, after, during, t0, name, expect_restarts):
    t_w = journal_mono(entries, r"Watchdog timeout", after_s=t0)
    # The last WATCHDOG=1 systemd received, read while hpsd was stalled.
    t_p = mono_s(during, "WatchdogTimestampMonotonic")
    if check(t0 > 0 and t_p is not None and t_p - t0 <= POLL_S + 0.02,
             f"no ping vouched for the stalled cycle: the last came "
             f"{(t_p - t0) if t_p and t0 else float('nan'):+.3f} s from the stall (<= one {POLL_S} s poll)"):
        figures[f"{name}_last_ping_s"] = t_p - t0
    if t_p is not None and t_w is not None:
        dt = t_w - t_p
        figures[f"{name}_ping_to_watchdog_s"] = dt
        check(WATCHDOG_S <= dt <= WATCHDOG_S + SD_EVENT_ACCURACY_S + 0.05,
              f"systemd fired {dt:.3f} s after the last ping (WatchdogSec {WATCHDOG_S} s, "
              f"+ <= {SD_EVENT_ACCURACY_S} s timer accuracy)")
    t_r = mono_s(after, "ActiveEnterTimestampMonotonic")
    check(after.get("NRestarts") == expect_restarts and after.get("ActiveState") == "active",
          f"restarted (NRestarts={after.get('NRestarts')}, {after.get('ActiveState')})")
    failed = journal_mono(entries, r"Failed with result 'watchdog'", after_s=t0)
    check(failed is not None, "journal: 'Failed with result 'watchdog''")
    if check(t0 > 0 and t_w is not None, "journal: systemd's 'Watchdog timeout'"):
        dt = t_w - t0
        figures[f"{name}_to_watchdog_s"] = dt
        lo, hi = WATCHDOG_S - PING_S, WATCHDOG_S + MARGIN_S
        check(lo <= dt <= hi, f"watchdog fired {dt:.3f} s after the stall (within [{lo:.1f}, {hi:.1f}] s: "
              f"WatchdogSec {WATCHDOG_S} s less the ping period, plus one poll, systemd's 0.25 s timer accuracy and 0.15 s)")
    if t_r is not None and t0 > 0:
        dt = t_r - t0
        figures[f"{name}_to_ready_again_s"] = dt
        hi = WATCHDOG_S + MARGIN_S + RESTART_S + 1.0
        check(dt <= hi, f"READY again {dt:.3f} s after the stall (<= {hi:.1f} s: watchdog + RestartSec + 1 s start)")


if __name__ == "__main__":
    sys.exit(main())
