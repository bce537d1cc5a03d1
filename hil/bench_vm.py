#!/usr/bin/env python3
"""hil/bench-vm.sh's figures -> DIR/perf-vm.json.

  bench_vm.py DIR --kernel K --clock C

DIR/cyclictest.txt: cyclictest -q -N -h's histogram (1 ns buckets): wake-up
lateness p50/p99/max; DIR/deadline/baseline-hpsd.log: hpsd alone for as long,
its closing summary's late_p50/p99/max_us; and their ratios. Both quantiles
are HdrHistogram's (the smallest value with ceil(q n) values at or below):
cyclictest's exact to 1 ns, hpsd's the upper edge of its bucket (1 % at
most; `resolution_us` gives the bucket's width at the p99).

DIR/reflector/candump.log: the bare C reflector (hil/bench/reflector.c) echoing
every corner-0 sensor frame (0x100) as 0x7F0 with the same payload: each reply
is matched to its sample by the payload (which carries the sample's alive
counter and CRC), exactly. DIR/deadline and DIR/sensor: hpsd's HIL sessions
at trigger = "deadline" and "sensor"; the valve command (0x0A0) carries hpsd's
own alive counter, not the sample's, so a sample is matched to the first valve
command after it, before the next sample (the command computed from it as
the newest sample). Times are candump's kernel receive timestamps (-L, 1 us).
Also the fields of hpsd's closing summary of both sessions (age_*, late_*,
compute_*, overruns, triggered), and DIR/syscalls.txt and
DIR/syscalls-host.txt (hil/bench/syscalls.c in the guest on vcan0, on the
host without CAN: `name ns` lines, medians) as `syscalls_ns`.
"""
import argparse
import json
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from hpsd_log import closing_summary  # noqa: E402

SENSOR, VALVE, ECHO = 0x100, 0x0A0, 0x7F0


def frames(path):
    """(t_s, id, data hex) of each candump -L line."""
    out = []
    for line in open(path):
        p = line.split()
        if len(p) < 3 or not p[0].startswith("("):
            continue
        ident, _, data = p[2].partition("#")
        out.append((float(p[0].strip("()")), int(ident, 16), data))
    return out


def stats_us(lat_s, unmatched):
    # candump -L stamps have 1 us; the rounding drops the float noise of
    # differencing epoch seconds.
    lat = sorted(round(1e6 * x, 1) for x in lat_s)
    if not lat:
        return {"n": 0, "unmatched": unmatched}
    q = lambda f: lat[min(len(lat) - 1, int(f * len(lat)))]  # noqa: E731
    return {"n": len(lat), "unmatched": unmatched, "p50_us": q(0.5), "p99_us": q(0.99), "max_us": lat[-1]}


def quantile_count(q, n):
    """The rank of the q-quantile of n values, as HdrHistogram's
    value_at_quantile (hpsd's histograms): ceil(q n), at least 1."""
    return max(1, math.ceil(q * n))


def hdr_bucket_ns(v_ns):
    """Width of hpsd's histogram bucket at v_ns (src/rt/stats.rs: HdrHistogram,
    1 ns lowest, 2 significant digits: 256 sub-buckets, 1 ns up to 256 ns,
    then 2^(floor(log2 v) - 7)); a quantile is its bucket's upper edge."""
    v = max(1, int(v_ns))
    return 1 if v < 256 else 2 ** (v.bit_length() - 1 - 7)


def cyclictest(path):
    """p50/p99/max of cyclictest -N -h's histogram (`bucket_ns count` lines,
    1 ns buckets), each quantile the smallest value with at least
    ceil(q n) of the n values at or below it (hpsd's definition)."""
    hist, mx, overflows = [], None, 0
    for line in open(path):
        p = line.split()
        if line.startswith("# Max Latencies:"):
            mx = float(p[3]) / 1e3
        elif line.startswith("# Histogram Overflows:"):
            overflows = int(p[3])
        elif len(p) == 2 and p[0].isdigit() and p[1].isdigit() and int(p[1]):
            hist.append((int(p[0]), int(p[1])))
    n = sum(c for _, c in hist) + overflows
    if n == 0:
        return {"n": 0}

    def q(f):
        rank, acc = quantile_count(f, n), 0
        for b, c in hist:
            acc += c
            if acc >= rank:
                return b / 1e3
        return mx  # in the overflow, beyond the histogram's range

    return {"n": n, "p50_us": q(0.5), "p99_us": q(0.99), "max_us": mx, "overflows": overflows, "resolution_us": 0.001}


def syscalls(path):
    """hil/bench/syscalls.c's `name ns` lines, if it ran."""
    if not os.path.exists(path):
        return None
    out = {}
    for line in open(path):
        p = line.split()
        if len(p) == 2 and p[1].lstrip("-").isdigit():
            out[p[0]] = int(p[1])
    return out or None


def reflector(path):
    """Sample to its echo, matched by payload."""
    pending, lat, samples = {}, [], 0
    for t, i, d in frames(path):
        if i == SENSOR:
            pending[d] = t
            samples += 1
        elif i == ECHO and d in pending:
            lat.append(t - pending.pop(d))
    return stats_us(lat, samples - len(lat))


def hpsd(path):
    """Sample to the first valve command after it, before the next sample."""
    lat, last, samples = [], None, 0
    for t, i, _ in frames(path):
        if i == SENSOR:
            samples += 1
            last = t
        elif i == VALVE and last is not None:
            lat.append(t - last)
            last = None
    return stats_us(lat, samples - len(lat))


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("dir")
    p.add_argument("--kernel", required=True)
    p.add_argument("--clock", required=True)
    a = p.parse_args()
    d = a.dir
    r = {
        "what": "reaction time: a corner-0 sensor frame on vcan0 to the frame sent in answer "
        "(candump -L kernel timestamps), one VM boot, the same plant and scenario",
        "kernel": a.kernel,
        "clock": a.clock,
        "reaction": {
            "reflector": reflector(f"{d}/reflector/candump.log"),
            "hpsd_deadline": hpsd(f"{d}/deadline/candump.log"),
            "hpsd_sensor": hpsd(f"{d}/sensor/candump.log"),
        },
        "hpsd_summary": {m: closing_summary(f"{d}/{m}/hpsd.log") for m in ("deadline", "sensor")},
    }
    ct = cyclictest(f"{d}/cyclictest.txt")
    alone = closing_summary(f"{d}/deadline/baseline-hpsd.log") or {}
    hp = {k: alone.get(f"late_{k}") for k in ("p50_us", "p99_us", "max_us")}
    hp["cycles"] = alone.get("cycles")
    if hp.get("p99_us") is not None:
        hp["resolution_us"] = hdr_bucket_ns(hp["p99_us"] * 1e3) / 1e3
    r["wakeup_lateness"] = {"cyclictest": ct, "hpsd_alone": hp}
    for k in ("p50_us", "p99_us", "max_us"):
        if ct.get(k) and hp.get(k) is not None:
            r["wakeup_lateness"][f"{k[:-3]}_ratio"] = hp[k] / ct[k]
    rx = r["reaction"]
    for m in ("hpsd_deadline", "hpsd_sensor"):
        if rx[m].get("p99_us") and rx["reflector"].get("p99_us"):
            r[f"{m}_p99_over_reflector"] = rx[m]["p99_us"] / rx["reflector"]["p99_us"]
    r["syscalls_ns"] = {"guest": syscalls(f"{d}/syscalls.txt"), "host": syscalls(f"{d}/syscalls-host.txt")}
    json.dump(r, open(f"{d}/perf-vm.json", "w"), indent=2)
    w = r["wakeup_lateness"]
    for m in ("cyclictest", "hpsd_alone"):
        s = w[m]
        print(f"wake-up late {m:10s} p50 {s.get('p50_us') or float('nan'):7.3f} us  p99 {s.get('p99_us') or float('nan'):7.3f} us  "
              f"max {s.get('max_us') or float('nan'):7.3f} us")
    print("hpsd / cyclictest: " + ", ".join(f"{k} {w[k]:.2f}" for k in ("p50_ratio", "p99_ratio", "max_ratio") if k in w))
    for m, s in rx.items():
        print(f"{m:14s} n {s['n']:5d} unmatched {s['unmatched']:3d}  "
              f"p50 {s.get('p50_us', float('nan')):7.1f} us  p99 {s.get('p99_us', float('nan')):7.1f} us  "
              f"max {s.get('max_us', float('nan')):7.1f} us")
    for m in ("hpsd_deadline", "hpsd_sensor"):
        if f"{m}_p99_over_reflector" in r:
            print(f"{m} p99 / reflector p99 = {r[f'{m}_p99_over_reflector']:.2f}")
    for m, h in r["hpsd_summary"].items():
        if h:
            print(f"hpsd {m}: age p50 {h['age_p50_us']:.1f} p99 {h['age_p99_us']:.1f} us, late p99 {h['late_p99_us']:.1f} "
                  f"max {h['late_max_us']:.1f} us, compute p99 {h['compute_p99_us']:.1f} us, overruns {h['overruns']:.0f}, "
                  f"triggered {h.get('triggered', 0):.0f} of {h['cycles']:.0f} cycles")
    for where, c in r["syscalls_ns"].items():
        if c:
            print(f"system calls, {where}: " + ", ".join(f"{k} {v} ns" for k, v in c.items()))


if __name__ == "__main__":
    main()
