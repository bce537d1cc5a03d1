#!/usr/bin/env python3
"""Measure the fault-injection run of hil/faults.sh into DIR/faults.json.

    faults_report.py DIR [--timeout-s 0.020]

Reads DIR/candump.log (candump -L, kernel timestamps) and hpsd's counters from
the last line of DIR/hpsd.log. One entry per case: its name, the measured
figure, its limit and pass/fail. Exits nonzero if any case fails.
"""
import argparse
import json
import re
import sys

ID_SENSORS, ID_VALVE, ID_STATUS = 0x100, 0x0A0, 0x300
STATE = {0: "Init", 1: "Active", 2: "FailSafe", 3: "Stopping"}
F_SENSOR_TIMEOUT, F_FOREIGN, F_BUS = 1 << 0, 1 << 4, 1 << 5


def parse(path):
    frames = []
    for line in open(path):
        m = re.match(r"\((\d+\.\d+)\)\s+\S+\s+([0-9A-Fa-f]+)#([0-9A-Fa-f]*)", line)
        if m:
            frames.append((float(m.group(1)), int(m.group(2), 16), bytes.fromhex(m.group(3))))
    return frames


def counters(log):
    last = [l for l in open(log) if "neutral sent" in l]
    if not last:
        return {}
    return {k: int(v) for k, v in re.findall(r"(\w+)=(\d+)\b", last[-1])}


def main():
    p = argparse.ArgumentParser()
    p.add_argument("dir")
    p.add_argument("--timeout-s", type=float, default=0.020)
    p.add_argument("--injected", type=int, default=10)
    a = p.parse_args()
    fr = parse(f"{a.dir}/candump.log")
    c = counters(f"{a.dir}/hpsd.log")
    marks = {}
    for t, i, d in fr:
        if i in (0x7F0, 0x7F1) and d:
            marks[(i, d[0])] = t
    win = lambda n: (marks.get((0x7F0, n)), marks.get((0x7F1, n)))
    valve = [(t, int.from_bytes(d[0:2], "little", signed=True) / 32767.0, d[2] & 3) for t, i, d in fr if i == ID_VALVE and len(d) == 8]
    status = [(t, STATE.get(d[0] & 7, "?"), d[1]) for t, i, d in fr if i == ID_STATUS and len(d) == 8]
    # (time, overruns since start) from the status frames.
    overruns = [(t, int.from_bytes(d[2:4], "little")) for t, i, d in fr if i == ID_STATUS and len(d) == 8]
    sensors = [t for t, i, d in fr if i == ID_SENSORS and len(d) == 8]
    cases = []

    def case(name, figure, unit, limit, ok, **detail):
        cases.append({"name": name, "figure": figure, "unit": unit, "limit": limit, "pass": bool(ok), **detail})

    def max_spool(t0, t1):
        v = [abs(s) for t, s, _ in valve if t0 <= t <= t1]
        return max(v) if v else None

    for n, name, key in ((1, "bad CRC", "crc_errors"), (2, "repeated counter", "counter_repeats"),
                         (3, "counter jump", "counter_jumps"), (4, "wrong length", "length_errors")):
        t0, t1 = win(n)
        got = c.get(key)
        if n == 2 and got is not None:
            # A stale copy that reaches hpsd after the plant's next frame is a
            # jump back, not a repeat: rejected all the same. Count both.
            got = got + max(0, c.get("counter_jumps", 0) - 2 * a.injected)
        spool = max_spool(t0, t1) if t0 and t1 else None
        exact = key in ("crc_errors", "length_errors")
        ok = got is not None and (got == a.injected if exact else got >= a.injected) and spool is not None and spool <= 0.05
        unit = "frames counted by hpsd" if n != 2 else "frames counted by hpsd (repeats, plus jumps beyond the 2 per injection of case 3)"
        case(f"{name}: rejected and counted, output unaffected", got, unit,
             f"{'==' if exact else '>='} {a.injected} injected; |spool| <= 0.05 in the window", ok,
             max_abs_spool_in_window=spool, hpsd_counter=key, hpsd_count=c.get(key))

    def rate(t0, t1):
        n = sum(1 for t, _, _ in valve if t0 <= t <= t1)
        return n / (t1 - t0) if t1 > t0 else 0.0

    (b0, b1), (f0, f1) = win(6), win(5)
    if all((b0, b1, f0, f1)):
        rb, rf = rate(b0, b1), rate(f0, f1)
        flood_frames = sum(1 for t, i, _ in fr if i == 0x555 and f0 <= t <= f1)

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
        # The rate and the Active share are also judged against the same run
        # without the flood, which tells a cost of the flood from one of the
        # machine.
        ok = (flood_frames > 0 and share is not None and share < 0.001
              and rf >= 0.97 * rb and af >= 0.97 * ab)
        case("flood of unrelated frames: control continues", share, "overruns per cycle during the flood",
             "< 0.1 % of cycles; valve rate and Active share >= 97 % of the 2 s before", ok,
             overruns_flood=n_flood, cycles_flood=cycles_flood,
             valve_rate_flood_hz=rf, valve_rate_baseline_hz=rb, ratio=rf / rb if rb else None,
             flood_frames_per_s=flood_frames / (f1 - f0),
             active_share_flood=af, active_share_baseline=ab)
    else:
        case("flood of unrelated frames: control continues", None, "", "", False, error="markers missing")

    t0, t1 = win(7)
    # The foreign frames: spool 0.5, active — hpsd holds a flat road near 0.
    sent = next((t for t, s, m in valve if t0 and t >= t0 and m == 1 and abs(s - 0.5) < 1e-3), None)
    first = next((t for t, s, f in status if sent and t >= sent and f & F_FOREIGN), None)
    lat = first - sent if first and sent else None
    case("second sender on the valve-command ID: detected", lat, "s from the first foreign frame to FaultForeignSender in the status",
         "<= 0.15 s", lat is not None and lat <= 0.15, hpsd_foreign_commands=c.get("foreign_commands"))

    t0, t1 = win(8)
    rec = None
    if t0 and t1:
        # From the marker on: under the VM's virtual clock the link goes down
        # right after it.
        after = [t for t, i, _ in fr if t0 <= t <= t1 + 5]
        gaps = [(after[k + 1] - after[k], after[k + 1]) for k in range(len(after) - 1)]
        gap, link_up = max(gaps) if gaps else (0, None)
        back = next((t for t, s, f in status if link_up and t >= link_up and s == "Active"), None)
        rec = back - link_up if back and link_up else None
        case("vcan0 down 1 s then up: recovers without a restart", rec, "s from the link back to Active",
             "<= 0.5 s", rec is not None and rec <= 0.5, outage_s=gap)

    t0, t1 = win(9)
    last = max((t for t in sensors if t0 and t0 - 1 <= t <= t1), default=None)
    neutral = next((t for t, s, m in valve if last and t > last and m == 0), None)
    lat = neutral - last if neutral and last else None
    case("hps-plant killed: neutral within the sensor timeout", lat, "s from the last sensor frame to the first neutral command",
         f"<= {a.timeout_s} s", lat is not None and lat <= a.timeout_s)

    t0, t1 = win(10)
    first = next((t for t in sensors if t0 and t >= t0), None)
    act = next((t for t, s, f in status if first and t >= first and s == "Active"), None)
    lat = act - first if act and first else None
    case("hps-plant restarted: Active again", lat, "s from the first valid sensor frame to an Active status",
         "<= 0.1 s", lat is not None and lat <= 0.1)

    rc = open(f"{a.dir}/hpsd.rc").read().strip() if __import__("os").path.exists(f"{a.dir}/hpsd.rc") else "?"
    case("hpsd ran through every fault and exited 0 on SIGTERM", rc, "exit code", "0", rc == "0")

    out = {"cases": cases, "hpsd_counters": c}
    json.dump(out, open(f"{a.dir}/faults.json", "w"), indent=2)
    for k in cases:
        fig = k["figure"]
        fig = f"{fig:.4g}" if isinstance(fig, float) else fig
        extra = f"; max |spool| {k['max_abs_spool_in_window']:.4f}" if k.get("max_abs_spool_in_window") is not None else ""
        if k.get("flood_frames_per_s") is not None:
            extra = (f"; {k['overruns_flood']} overruns in {k['cycles_flood']:.0f} cycles, flood {k['flood_frames_per_s']:.0f} frames/s,"
                     f" valve {k['valve_rate_flood_hz']:.1f} Hz against {k['valve_rate_baseline_hz']:.1f} Hz before")
        print(f"  {'ok  ' if k['pass'] else 'FAIL'}  {k['name']}: {fig} {k['unit']} (limit {k['limit']}){extra}")
    failed = sum(not k["pass"] for k in cases)
    print(f"fault cases: {len(cases) - failed} passed, {failed} failed")
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
