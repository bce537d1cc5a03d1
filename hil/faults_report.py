#!/usr/bin/env python3
"""Measure the fault-injection run of hil/faults.sh into DIR/faults.json.

    faults_report.py DIR [--timeout-s 0.020] [--injected 10]

A full-car session (hpsd.toml with [can] corners = [0, 1, 2, 3]; faults.sh
CAR=full) has its own cases (fullcar_cases): the corner lost, the
vehicle-dynamics frame lost and implausible (found in the log by their
frames, counted against the plant's own count), the bad-CRC FD frame and
the classic frame on an FD ID (hpsd's counters and the log's, kind by kind).

Reads DIR/candump.log (candump -L, kernel timestamps), hpsd's `counters`
lines (one per SIGUSR1, in the order of DIR/snapshots.txt) and its closing
line from DIR/hpsd.log, and the injection record DIR/injections.txt. One
entry per case: its name, the measured figure, its limit and pass/fail, each
judged on the case's own window (between its marker frames). Exits nonzero if
any case fails.

The rejected frames of each window are counted twice, independently: by
hpsd (the difference of its counters around the case) and from the log, by
this script's own E2E receiver (CRC-8 J1850 over the ID and payload, the
alive counter with the receiver rule of hps::protocol::e2e, the frame
length). Both must equal what was injected, kind by kind.
"""
import argparse
import json
import os
import re
import sys
import tomllib

from e2e_oracle import E2eRx, crc8_j1850, parse_frames
from hpsd_log import closing_summary, fields

ID_SENSORS, ID_VALVE, ID_STATUS, ID_FLOOD = 0x100, 0x0A0, 0x300, 0x555
STATE = {0: "Init", 1: "Active", 2: "FailSafe", 3: "Stopping"}
F_SENSOR_TIMEOUT, F_FOREIGN, F_BUS = 1 << 0, 1 << 4, 1 << 5
# hps-inject's implausible stroke, 0.25 m at 1e-5 m per bit.
BOGUS_STROKE_RAW = 25000
# Bits of a classic 8-byte data frame with a standard ID, without stuffing.
FRAME_BITS = 111
REJECT_KINDS = ("crc_errors", "counter_repeats", "counter_jumps", "length_errors")


def classify_sensor_frames(frames, max_jump):
    """(time, verdict, bogus) of every corner-0 sensor frame, in log order:
    verdict None (accepted) or the kind of rejection."""
    rx = E2eRx(max_jump)
    out = []
    for t, i, d in frames:
        if i != ID_SENSORS:
            continue
        bogus = len(d) >= 6 and int.from_bytes(d[4:6], "little", signed=True) == BOGUS_STROKE_RAW
        if len(d) != 8:
            out.append((t, "length_errors", bogus))
        elif crc8_j1850(ID_SENSORS, d[:7]) != d[7]:
            out.append((t, "crc_errors", bogus))
        else:
            out.append((t, rx.check(d[6] >> 4), bogus))
    return out

# The full car's CAN FD frames (config/hps.dbc).
ID_FD_SENSORS, ID_FD_VALVES, ID_VEHICLE, ID_FULL_STATUS = 0x110, 0x0B0, 0x210, 0x310
FD_REJECT_KINDS = REJECT_KINDS + ("format_errors",)


def fd_corner_valid(d, k):
    """FdSensors: corner k's four valid bits (bits 320+4k..323+4k) all set."""
    return (d[40 + k // 2] >> (4 * (k % 2))) & 0xF == 0xF


def fd_modes(d):
    """ValveCommands: the four corners' modes (bits 64+2k), 1 Active."""
    return [(d[8] >> (2 * k)) & 3 for k in range(4)]


def fd_spools(d):
    return [int.from_bytes(d[2 * k:2 * k + 2], "little", signed=True) / 32767.0 for k in range(4)]


def fd_status(d):
    """FullCarStatus: (state, car faults, [corner faults], feed-forward off)."""
    corner = [(d[2 + k // 2] >> (4 * (k % 2))) & 0x7 for k in range(4)]
    return STATE.get(d[0] & 7, "?"), d[1], corner, bool(d[0] & 0x08)


def fullcar_cases(d, fr4, case, win, snap, cfg):
    """The full car's session (hil/faults.sh CAR=full): see its header."""
    ok_fd = [(t, i, x) for t, i, x, fd in fr4 if fd and i in (ID_FD_SENSORS, ID_FD_VALVES, ID_VEHICLE, ID_FULL_STATUS)
             and len(x) >= 12 and crc8_j1850(i, x[:-1]) == x[-1]]
    sensors = [(t, x) for t, i, x in ok_fd if i == ID_FD_SENSORS and len(x) == 48]
    valves = [(t, fd_modes(x), fd_spools(x)) for t, i, x in ok_fd if i == ID_FD_VALVES and len(x) == 12]
    status = [(t,) + fd_status(x) for t, i, x in ok_fd if i == ID_FULL_STATUS and len(x) == 12]
    vehicle = [(t, int.from_bytes(x[2:4], "little", signed=True) * 1e-3) for t, i, x in ok_fd if i == ID_VEHICLE and len(x) == 12]
    pm_path = f"{d}/plant/plant-metrics.json"
    pm = json.load(open(pm_path)) if os.path.exists(pm_path) else {}
    injected = pm.get("frame_faults") or {}
    ff = cfg.get("car", {}).get("feedforward", {})
    ff_timeout = ff.get("timeout_s", 0.030)
    a_y_max = ff.get("a_y_max_m_s2", 12.0)
    resume = ff.get("resume_samples", 3)
    timeout = cfg.get("supervisor", {}).get("sensor_timeout_s", 0.020)

    def all_active(t0, t1):
        """(valve frames in [t0, t1], of them not all four Active, statuses not Active)."""
        v = [m for t, m, _ in valves if t0 <= t <= t1]
        return len(v), sum(1 for m in v if any(x != 1 for x in m)), sum(1 for t, st, *_ in status if t0 <= t <= t1 and st != "Active")

    # 1. One corner's sensors lost (the plant clears its valid bits).
    k = 3
    name = "one corner's sensors lost (RR valid bits cleared): all four neutral, the status names it"
    inv = [t for t, x in sensors if not fd_corner_valid(x, k)]
    others_bad = sum(1 for t, x in sensors if any(not fd_corner_valid(x, j) for j in range(4) if j != k))
    if inv:
        first_inv = inv[0]
        last = max((t for t, x in sensors if t < first_inv and fd_corner_valid(x, k)), default=None)
        back = next((t for t, x in sensors if t > first_inv and fd_corner_valid(x, k)), None)
        neutral = next((t for t, m, _ in valves if last and t > last and all(x == 0 for x in m)), None)
        lat = neutral - last if neutral and last else None
        named = next((t for t, st, f, cf, _ in status if last and t > last and st == "FailSafe"
                      and cf[k] != 0 and all(cf[j] == 0 for j in range(4) if j != k)
                      and f & (F_SENSOR_TIMEOUT | 0x02)), None)
        named_lat = named - last if named and last else None
        driven = sum(1 for t, m, _ in valves if neutral and back and neutral < t <= back and any(x == 1 for x in m))
        again = next((t for t, st, *_ in status if back and t >= back and st == "Active"), None)
        again_lat = again - back if again and back else None
        n_inj = injected.get("corner_invalid_frames")
        ok = (lat is not None and lat <= timeout and named_lat is not None and named_lat <= timeout and driven == 0
              and again_lat is not None and again_lat <= 0.1 and others_bad == 0 and n_inj == len(inv))
        case(name, lat, "s from the corner's last valid frame to the first frame with all four valves neutral",
             f"<= {timeout} s, and a FullCarStatus FailSafe naming RR alone within it; no active command until it is back; "
             f"Active again <= 0.1 s after; the log's invalid frames == the plant's ({n_inj}); other corners valid", ok,
             invalid_frames_on_bus=len(inv), invalid_frames_by_plant=n_inj, other_corners_invalid_frames=others_bad,
             status_naming_corner_latency_s=named_lat, active_commands_before_back=driven,
             invalid_s=(back - first_inv) if back else None, active_again_after_s=again_lat)
    else:
        case(name, None, "", "", False, error="no FdSensors frame with the corner's valid bits cleared")

    # 2. The vehicle-dynamics frame lost: feed-forward off, levelling on.
    name = "vehicle-dynamics frame lost: feed-forward off, valves stay Active"
    gaps = [(vehicle[j + 1][0] - vehicle[j][0], vehicle[j][0], vehicle[j + 1][0]) for j in range(len(vehicle) - 1)]
    gap = max(gaps, default=None)
    if gap and gap[0] > 0.05:
        g, t_last, t_next = gap
        off = next((t for t, st, f, cf, o in status if t > t_last and o), None)
        lat = off - t_last if off else None
        on = next((t for t, st, f, cf, o in status if off and t > max(off, t_next) and not o), None)
        on_lat = on - t_next if on else None
        n, not_active, st_bad = all_active(t_last, t_next + 0.1)
        lost_by_plant = injected.get("vehicle_frames_dropped")
        ok = (lat is not None and lat <= ff_timeout + 0.002 and n > 0 and not_active == 0 and st_bad == 0
              and on_lat is not None and on_lat <= resume * 0.01 + 0.002
              and lost_by_plant is not None and abs(g / 0.01 - 1 - lost_by_plant) <= 1)
        case(name, lat, "s from the last VehicleDynamics frame to the FullCarStatus with FeedForwardOff",
             f"<= the feed-forward timeout {ff_timeout} s + 2 ms; every valve frame all four Active and every status Active "
             f"until 0.1 s after the frame is back; FeedForwardOff clear again <= {resume} frames + 2 ms after it is back; the gap == the plant's dropped frames", ok,
             gap_s=g, dropped_by_plant=lost_by_plant, valve_frames=n, valve_frames_not_all_active=not_active,
             statuses_not_active=st_bad, feed_forward_off_cleared_after_s=on_lat)
    else:
        case(name, None, "", "", False, error=f"no gap in the VehicleDynamics frames (largest {gap and gap[0]})")

    # 3. The vehicle-dynamics frame implausible.
    name = "vehicle-dynamics frame implausible (a_y beyond the limit): feed-forward off, valves stay Active"
    imp = [t for t, a_y in vehicle if abs(a_y) > a_y_max]
    if imp:
        off = next((t for t, st, f, cf, o in status if t >= imp[0] and o), None)
        lat = off - imp[0] if off else None
        n, not_active, st_bad = all_active(imp[0], imp[-1] + 0.1)
        by_plant = injected.get("vehicle_frames_implausible")
        ok = (lat is not None and lat <= 0.002 and n > 0 and not_active == 0 and st_bad == 0 and by_plant == len(imp))
        case(name, lat, "s from the first implausible VehicleDynamics frame to the FullCarStatus with FeedForwardOff",
             f"<= 2 ms (the next cycle); every valve frame all four Active and every status Active until 0.1 s after the last; "
             f"the log's implausible frames == the plant's ({by_plant})", ok,
             implausible_frames_on_bus=len(imp), implausible_by_plant=by_plant, valve_frames=n,
             valve_frames_not_all_active=not_active, statuses_not_active=st_bad)
    else:
        case(name, None, "", "", False, error=f"no VehicleDynamics frame with |a_y| > {a_y_max} m/s^2")

    # 4, 5. Bad CRC on the FD sensor frame; a classic frame on its ID.
    expect = {0x11: ("bad CRC on the FD sensor frame", {"crc_errors"}),
              0x12: ("classic frame on the FD sensor frame's ID", {"length_errors", "format_errors"})}
    for n_case, (name, kinds) in expect.items():
        name = f"{name}: rejected and counted"
        t0, t1 = win(n_case)
        if not (t0 and t1):
            case(name, None, "", "", False, error="markers missing")
            continue
        rx = E2eRx(cfg.get("supervisor", {}).get("max_counter_jump", 2))
        log = dict.fromkeys(FD_REJECT_KINDS, 0)
        for t, i, x, fd in fr4:
            if i != ID_FD_SENSORS or not (t0 <= t <= t1):
                continue
            if not fd:
                log["format_errors"] += 1
                log["length_errors"] += 1
            elif len(x) != 48:
                log["length_errors"] += 1
            elif crc8_j1850(i, x[:-1]) != x[-1]:
                log["crc_errors"] += 1
            else:
                v = rx.check(x[-2] >> 4)
                if v in log:
                    log[v] += 1
        b, e = snap.get((f"{n_case:02X}", "before")), snap.get((f"{n_case:02X}", "after"))
        hp = {k2: int(e.get(k2, 0) - b.get(k2, 0)) for k2 in FD_REJECT_KINDS} if b and e and "format_errors" in e else None
        inj = 10
        ok = (hp is not None and hp == log and all(hp[k2] == inj for k2 in kinds)
              and all(hp[k2] == 0 for k2 in FD_REJECT_KINDS if k2 not in kinds))
        n, not_active, st_bad = all_active(t0, t1)
        case(name, hp and sum(hp[k2] for k2 in kinds) // len(kinds), f"frames rejected by hpsd in the window ({' and '.join(sorted(kinds))})",
             f"== {inj} injected, == the log's own count, kind by kind; no other rejection in the window", ok,
             rejected_by_log_kind=log, rejected_by_hpsd_kind=hp, injected_on_bus=sum(log[k2] for k2 in kinds) // len(kinds),
             max_abs_spool_in_window=max((max(abs(x) for x in sp) for t, m, sp in valves if t0 <= t <= t1), default=None),
             valve_frames_not_all_active=not_active, statuses_not_active=st_bad)

    prc = open(f"{d}/plant.rc").read().strip() if os.path.exists(f"{d}/plant.rc") else None
    case("hps-plant ran the scenario to its end", prc, "exit code", "0; completed", prc == "0" and pm.get("completed") is True)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("dir")
    p.add_argument("--timeout-s", type=float, default=0.020)
    p.add_argument("--injected", type=int, default=10)
    p.add_argument("--recovery-limit-s", type=float, default=0.12,
                   help="link back -> Active: one reopen interval (0.1 s) plus the resume frames")
    a = p.parse_args()
    d = a.dir
    fr4 = parse_frames(f"{d}/candump.log")
    fr = [(t, i, x) for t, i, x, _ in fr4]
    hpsd_log = open(f"{d}/hpsd.log").read().splitlines()
    closing = closing_summary(f"{d}/hpsd.log")
    c = {k: int(v) for k, v in closing.items()} if closing else {}
    cfg_path = f"{d}/in/config/hpsd.toml"
    cfg = tomllib.load(open(cfg_path, "rb")) if os.path.exists(cfg_path) else {}
    max_jump = cfg.get("supervisor", {}).get("max_counter_jump", 2)
    full = cfg.get("can", {}).get("corners") == [0, 1, 2, 3]
    bitrate = cfg.get("can", {}).get("bitrate_bps", 500000)

    snaps = [tuple(l.split()) for l in open(f"{d}/snapshots.txt")] if os.path.exists(f"{d}/snapshots.txt") else []
    counter_lines = [fields(l) for l in hpsd_log if re.search(r"\bcounters\b", l) and "rx_ok=" in l]
    snap = dict(zip(snaps, counter_lines))
    injections = open(f"{d}/injections.txt").read() if os.path.exists(f"{d}/injections.txt") else ""

    marks = {}
    for t, i, data in fr:
        if i in (0x7F0, 0x7F1) and data:
            marks.setdefault((i, data[0]), t)
    win = lambda n: (marks.get((0x7F0, n)), marks.get((0x7F1, n)))
    valve = [(t, int.from_bytes(x[0:2], "little", signed=True) / 32767.0, x[2] & 3) for t, i, x in fr if i == ID_VALVE and len(x) == 8]
    status = [(t, STATE.get(x[0] & 7, "?"), x[1]) for t, i, x in fr if i == ID_STATUS and len(x) == 8]
    # (time, overruns since start) from the status frames.
    overruns = [(t, int.from_bytes(x[2:4], "little")) for t, i, x in fr if i == ID_STATUS and len(x) == 8]
    sensors = [t for t, i, x in fr if i == ID_SENSORS and len(x) == 8]
    verdicts = classify_sensor_frames(fr, max_jump)
    cases = []

    def case(name, figure, unit, limit, ok, **detail):
        cases.append({"name": name, "figure": figure, "unit": unit, "limit": limit, "pass": bool(ok), **detail})

    case("the session: snapshots and injections", len(counter_lines), "hpsd counter lines for the SIGUSR1 snapshots",
         f"== {len(snaps)} snapshots taken; no injection failed",
         len(snaps) > 0 and len(counter_lines) == len(snaps) and not os.path.exists(f"{d}/injection-failed"),
         injection_failed=open(f"{d}/injection-failed").read().strip() if os.path.exists(f"{d}/injection-failed") else None)

    if full:
        fullcar_cases(d, fr4, case, win, snap, cfg)
    else:
        def max_spool(t0, t1):
            v = [abs(s) for t, s, _ in valve if t0 <= t <= t1]
            return max(v) if v else None

        # 1-4: each kind of bad frame, exactly as many rejected as injected, and
        # nothing else rejected in the window (no genuine frame lost with them).
        expect = {1: ("bad CRC", {"crc_errors"}), 2: ("repeated counter", {"counter_repeats", "counter_jumps"}),
                  3: ("counter jump", {"counter_jumps"}), 4: ("wrong length", {"length_errors"})}
        for n, (name, kinds) in expect.items():
            t0, t1 = win(n)
            if not (t0 and t1):
                case(f"{name}: rejected and counted, output unaffected", None, "", "", False, error="markers missing")
                continue
            inw = [v for v in verdicts if t0 <= v[0] <= t1]
            log = {k: sum(1 for v in inw if v[1] == k) for k in REJECT_KINDS}
            on_bus = sum(1 for v in inw if v[2])
            bogus_accepted = sum(1 for v in inw if v[2] and v[1] is None)
            b, e = snap.get((f"{n:02X}", "before")), snap.get((f"{n:02X}", "after"))
            hp = {k: int(e[k] - b[k]) for k in REJECT_KINDS} if b and e else None
            got_log = sum(log[k] for k in kinds)
            got_hpsd = sum(hp[k] for k in kinds) if hp else None
            others_zero = all(log[k] == 0 for k in REJECT_KINDS if k not in kinds) and hp is not None \
                and all(hp[k] == 0 for k in REJECT_KINDS if k not in kinds)
            spool = max_spool(t0, t1)
            ok = (on_bus == a.injected and got_log == a.injected and got_hpsd == a.injected and hp == log
                  and others_zero and bogus_accepted == 0 and spool is not None and spool <= 0.05)
            case(f"{name}: rejected and counted, output unaffected", got_hpsd,
                 f"frames rejected by hpsd in the window ({' + '.join(sorted(kinds))})",
                 f"== {a.injected} injected, == the log's own count, kind by kind; no other rejection in the window; |spool| <= 0.05", ok,
                 injected_on_bus=on_bus, rejected_by_log_kind=log, rejected_by_hpsd_kind=hp,
                 injected_accepted_by_log=bogus_accepted, max_abs_spool_in_window=spool)

        def rate(t0, t1):
            n = sum(1 for t, _, _ in valve if t0 <= t <= t1)
            return n / (t1 - t0) if t1 > t0 else 0.0

        (b0, b1), (f0, f1) = win(6), win(5)
        full_rate = bitrate / FRAME_BITS
        if all((b0, b1, f0, f1)):
            rb, rf = rate(b0, b1), rate(f0, f1)
            flood_t = [t for t, i, _ in fr if i == ID_FLOOD and f0 <= t <= f1]
            flood_rate = (len(flood_t) - 1) / (flood_t[-1] - flood_t[0]) if len(flood_t) > 1 and flood_t[-1] > flood_t[0] else 0.0

            def active_share(t0, t1):
                m = [mode for t, _, mode in valve if t0 <= t <= t1]
                return sum(1 for x in m if x == 1) / len(m) if m else 0.0

            ab, af = active_share(b0, b1), active_share(f0, f1)

            def overruns_in(t0, t1):
                """Overruns hpsd counted between the last status before t0 and
                the first after t1, and the cycles in that interval."""
                before = [(t, n) for t, n in overruns if t <= t0]
                after = [(t, n) for t, n in overruns if t >= t1]
                if not before or not after:
                    return None, None
                (ta, na), (tb, nb) = before[-1], after[0]
                return nb - na, (tb - ta) * 1000.0

            n_flood, cycles_flood = overruns_in(f0, f1)
            share = n_flood / cycles_flood if n_flood is not None and cycles_flood else None
            # The flood must be a real one: at least 90 % of the configured bus's
            # frame rate, for its 2 s. The rate and the Active share are judged
            # against the same run without the flood, which tells a cost of the
            # flood from one of the machine.
            ok = (flood_rate >= 0.9 * full_rate and len(flood_t) >= 0.9 * full_rate * 2.0
                  and share is not None and share < 0.001 and rf >= 0.97 * rb and af >= 0.97 * ab)
            case("flood of unrelated frames: control continues", share, "overruns per cycle during the flood",
                 f"flood >= 90 % of the bus's {full_rate:.0f} frames/s for 2 s; < 0.1 % of cycles overrun; valve rate and Active share >= 97 % of the 2 s before", ok,
                 overruns_flood=n_flood, cycles_flood=cycles_flood,
                 valve_rate_flood_hz=rf, valve_rate_baseline_hz=rb, ratio=rf / rb if rb else None,
                 flood_frames=len(flood_t), flood_frames_per_s=flood_rate, bus_full_rate_frames_per_s=full_rate,
                 flood_share_of_full_rate=flood_rate / full_rate,
                 active_share_flood=af, active_share_baseline=ab)
        else:
            case("flood of unrelated frames: control continues", None, "", "", False, error="markers missing")

        t0, t1 = win(7)
        # The foreign frames: spool 0.5, active — hpsd holds a flat road near 0.
        sent = next((t for t, s, m in valve if t0 and t >= t0 and m == 1 and abs(s - 0.5) < 1e-3), None)
        first = next((t for t, s, f in status if sent and t >= sent and f & F_FOREIGN), None)
        lat = first - sent if first and sent else None
        case("second sender on the valve-command ID: detected", lat, "s from the first foreign frame to FaultForeignSender in the status",
             "<= 0.15 s; hpsd counted the 5 foreign commands", lat is not None and lat <= 0.15 and c.get("foreign_commands") == 5,
             hpsd_foreign_commands=c.get("foreign_commands"))

        t0, t1 = win(8)
        if t0 and t1:
            # From the marker on: under the VM's virtual clock the link goes down
            # right after it. The outage is the longest silence on the bus.
            after = [t for t, i, _ in fr if t0 <= t <= t1 + 5]
            gaps = [(after[k + 1] - after[k], after[k + 1]) for k in range(len(after) - 1)]
            gap, link_up = max(gaps) if gaps else (0, None)
            after_up = [(t, s, f) for t, s, f in status if link_up and t >= link_up]
            first_status = after_up[0] if after_up else None
            back = next((t for t, s, f in after_up if s == "Active"), None)
            rec = back - link_up if back and link_up else None
            links_ok = (f"ok ip link set vcan0 down" in injections and f"ok ip link set vcan0 up" in injections)
            bus_fault_seen = first_status is not None and first_status[1] == "FailSafe" and bool(first_status[2] & F_BUS)
            case("vcan0 down 1 s then up: recovers without a restart", rec, "s from the link back to Active",
                 f"<= {a.recovery_limit_s} s; outage >= 0.9 s; first status after it FailSafe with FaultBusError; both ip link commands succeeded",
                 rec is not None and rec <= a.recovery_limit_s and gap >= 0.9 and bus_fault_seen and links_ok,
                 outage_s=gap, first_status_after=first_status and {"state": first_status[1], "faults": first_status[2]},
                 ip_link_commands_ok=links_ok)
        else:
            case("vcan0 down 1 s then up: recovers without a restart", None, "", "", False, error="markers missing")

        t0, t1 = win(9)
        last = max((t for t in sensors if t0 and t0 - 1 <= t <= t1), default=None)
        neutral = next((t for t, s, m in valve if last and t > last and m == 0), None)
        lat = neutral - last if neutral and last else None
        fault = next((t for t, s, f in status if last and t > last and s == "FailSafe" and f & F_SENSOR_TIMEOUT), None)
        flat = fault - last if fault and last else None
        driven = sum(1 for t, s, m in valve if neutral and t1 and neutral < t <= t1 and m == 1)
        case("hps-plant killed: neutral within the sensor timeout", lat, "s from the last sensor frame to the first neutral command",
             f"<= {a.timeout_s} s, and the status FailSafe + FaultSensorTimeout within it; no active command after",
             lat is not None and lat <= a.timeout_s and flat is not None and flat <= a.timeout_s and driven == 0,
             fault_status_latency_s=flat, active_commands_after_neutral=driven)

        t0, t1 = win(10)
        first = next((t for t in sensors if t0 and t >= t0), None)
        act = next((t for t, s, f in status if first and t >= first and s == "Active"), None)
        lat = act - first if act and first else None
        prc = open(f"{d}/plant2.rc").read().strip() if os.path.exists(f"{d}/plant2.rc") else None
        case("hps-plant restarted: Active again", lat, "s from the first valid sensor frame to an Active status",
             "<= 0.1 s; the plant exits 0 on SIGTERM", lat is not None and lat <= 0.1 and prc == "0", plant_exit_code=prc)

    rc = open(f"{d}/hpsd.rc").read().strip() if os.path.exists(f"{d}/hpsd.rc") else "?"
    case("hpsd ran through every fault and exited 0 on SIGTERM", rc, "exit code", "0", rc == "0")

    out = {"cases": cases, "hpsd_counters": c, "max_counter_jump": max_jump, "bitrate_bps": bitrate}
    json.dump(out, open(f"{d}/faults.json", "w"), indent=2)
    for k in cases:
        fig = k["figure"]
        fig = f"{fig:.4g}" if isinstance(fig, float) else fig
        extra = ""
        if k.get("rejected_by_hpsd_kind") is not None:
            nz = lambda m: {x: v for x, v in m.items() if v} or "none"
            extra = (f"; on the bus {k['injected_on_bus']}, log {nz(k['rejected_by_log_kind'])}, hpsd {nz(k['rejected_by_hpsd_kind'])},"
                     f" max |spool| {k['max_abs_spool_in_window']:.4f}")
        if k.get("flood_frames_per_s") is not None:
            extra = (f"; {k['overruns_flood']} overruns in {k['cycles_flood']:.0f} cycles, flood {k['flood_frames_per_s']:.0f} frames/s"
                     f" ({100 * k['flood_share_of_full_rate']:.1f} % of {k['bus_full_rate_frames_per_s']:.0f}),"
                     f" valve {k['valve_rate_flood_hz']:.1f} Hz against {k['valve_rate_baseline_hz']:.1f} Hz before")
        if k.get("outage_s") is not None:
            extra = f"; outage {k['outage_s']:.3f} s, first status after {k['first_status_after']}"
        if k.get("injection_failed"):
            extra = f"; injection failed: {k['injection_failed']}"
        if k.get("fault_status_latency_s") is not None:
            extra = f"; fault status after {k['fault_status_latency_s']:.4f} s"
        print(f"  {'ok  ' if k['pass'] else 'FAIL'}  {k['name']}: {fig} {k['unit']} (limit {k['limit']}){extra}")
    failed = sum(not k["pass"] for k in cases)
    print(f"fault cases: {len(cases) - failed} passed, {failed} failed")
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
