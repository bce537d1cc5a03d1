#!/usr/bin/env python3
"""Assertions on HIL run directories (report.json, candump.log).

  hil_checks.py run DIR [--final-stroke-mm X]   rates, CRC/counter errors, closed loop
  hil_checks.py agree DIR SIM_REPORT [--tol F]  HIL vs hps-sim (Wk rms, peak stroke)
  hil_checks.py failsafe DIR [--limit S]        neutral after the plant was killed
  hil_checks.py dbc-decode DBC LOG...           every frame decodes with cantools

Each prints the measured figures and exits nonzero when one is out of bounds.
"""
import argparse
import json
import sys

failures = []


def check(ok, what):
    print(("  ok    " if ok else "  FAIL  ") + what)
    if not ok:
        failures.append(what)


def load(path):
    with open(path) as f:
        return json.load(f)


def cmd_run(a):
    r = load(f"{a.dir}/report.json")
    bus = r["bus"]
    msgs = bus["messages"]
    print(f"{a.dir}: {bus['frames']} frames")
    check(bus["crc_errors"] == 0, f"CRC errors = {bus['crc_errors']}")
    check(bus["counter_errors"] == 0, f"counter errors = {bus['counter_errors']}")
    check(bus["unparsable_lines"] == 0, f"unparsable candump lines = {bus['unparsable_lines']}")
    base = (r.get("baseline") or {}).get("valve_rate_hz")
    if base is not None:
        print(f"  info  baseline: hpsd alone on this machine sends {base:.1f} Hz")
    for name in ("CornerSensors0", "ValveCommand0"):
        m = msgs.get(name)
        check(m is not None, f"{name} present")
        if m is None:
            continue
        err = abs(m["rate_hz"] - a.rate) / a.rate
        check(m["span_s"] >= a.min_span, f"{name} span {m['span_s']:.2f} s >= {a.min_span} s")
        what = f"{name} rate {m['rate_hz']:.1f} Hz, {100 * err:.2f} % from {a.rate:.0f} Hz (limit {100 * a.tol:.0f} %)"
        if err <= a.tol or base is None or base >= a.rate * (1 - a.tol):
            check(err <= a.tol, what)
        else:
            # The machine itself cannot give hpsd the rate (emulation): judge
            # against what hpsd alone got in the same boot, and say so.
            rel = m["rate_hz"] / base
            check(rel >= 1 - a.tol, f"{what}; EMULATION-LIMITED: hpsd alone got only {base:.1f} Hz here, the run reaches {100 * rel:.1f} % of that (limit {100 * (1 - a.tol):.0f} %)")
    for name in ("StrutPressures0", "ControllerStatus"):
        m = msgs.get(name, {})
        print(f"  info  {name} rate {m.get('rate_hz', 0):.2f} Hz, {m.get('count', 0)} frames")
    plant = r["plant"]
    check(plant is not None and plant.get("completed"), "plant completed the scenario")
    ctl = r["controller"]
    states = [s["state"] for s in ctl["state_changes"]]
    check("Active" in states, f"controller states {states} include Active")
    check(ctl["active_valve_commands"] > 0, f"{ctl['active_valve_commands']} active non-zero valve commands (loop closed)")
    if a.final_stroke_mm is not None and plant:
        s = abs(plant["final"]["stroke_m"]) * 1e3
        e = plant["metrics"]["levelling_error_m"] * 1e3
        check(s <= a.final_stroke_mm, f"final stroke |s| = {s:.3f} mm <= {a.final_stroke_mm} mm")
        check(e <= a.final_stroke_mm, f"levelling error (last 1 s) = {e:.3f} mm <= {a.final_stroke_mm} mm")


def cmd_agree(a):
    hil = load(f"{a.dir}/report.json")["plant"]["metrics"]
    runs = load(a.sim_report)["runs"]
    sim = next(r["metrics"] for r in runs if r["name"] == a.variant)
    for key in ("wk_rms_m_s2", "stroke_peak_m"):
        h, s = hil[key], sim[key]
        d = abs(h - s) / abs(s)
        check(d <= a.tol, f"{key}: HIL {h:.6g}, sim {s:.6g}, difference {100 * d:.2f} % (limit {100 * a.tol:.0f} %)")


def cmd_failsafe(a):
    f = load(f"{a.dir}/report.json")["failsafe"]
    check(f is not None, "fail-safe section present")
    if f is None:
        return
    lat = f["neutral_latency_s"]
    check(lat is not None and lat <= a.limit, f"first neutral command {1e3 * (lat or float('nan')):.2f} ms after the last sensor frame (limit {1e3 * a.limit:.1f} ms)")
    fl = f["fault_status_latency_s"]
    check(fl is not None, f"status frame with FailSafe + FaultSensorTimeout {1e3 * (fl or float('nan')):.1f} ms after the last sensor frame")
    check(f["active_commands_after_neutral"] == 0, f"active commands after neutral = {f['active_commands_after_neutral']}")


def cmd_dbc_decode(a):
    import cantools

    db = cantools.database.load_file(a.dbc)
    for log in a.logs:
        n = bad = 0
        with open(log) as fh:
            for line in fh:
                parts = line.split()
                if len(parts) < 3:
                    continue
                ident, _, data = parts[2].partition("#")
                n += 1
                try:
                    db.decode_message(int(ident, 16), bytes.fromhex(data))
                except Exception as e:  # noqa: BLE001 - any failure is a failure
                    bad += 1
                    if bad <= 3:
                        print(f"  cannot decode {parts[2]}: {e}")
        check(n > 0 and bad == 0, f"{log}: {n} frames, {bad} do not decode with {a.dbc} (cantools)")


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("dir")
    r.add_argument("--rate", type=float, default=1000.0)
    r.add_argument("--tol", type=float, default=0.03)
    r.add_argument("--min-span", type=float, default=5.0)
    r.add_argument("--final-stroke-mm", type=float)
    g = sub.add_parser("agree")
    g.add_argument("dir")
    g.add_argument("sim_report")
    g.add_argument("--variant", default="hydro-pid")
    g.add_argument("--tol", type=float, default=0.05)
    f = sub.add_parser("failsafe")
    f.add_argument("dir")
    f.add_argument("--limit", type=float, default=0.020)
    d = sub.add_parser("dbc-decode")
    d.add_argument("dbc")
    d.add_argument("logs", nargs="+")
    a = p.parse_args()
    {"run": cmd_run, "agree": cmd_agree, "failsafe": cmd_failsafe, "dbc-decode": cmd_dbc_decode}[a.cmd](a)
    if failures:
        print(f"{len(failures)} check(s) failed")
        sys.exit(1)


if __name__ == "__main__":
    main()
