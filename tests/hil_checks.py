#!/usr/bin/env python3
"""Assertions on HIL run directories (report.json, candump.log).

  hil_checks.py run DIR [--final-stroke-mm X]   rates, CRC/counter errors, the plant's
                                                counters, lockstep phase, closed loop
  hil_checks.py agree DIR SIM_REPORT [--tol F]  HIL vs hps-sim (setpoint, Wk rms, peak stroke)
  hil_checks.py fullcar-run DIR                 the full car on CAN FD: FD rates, the independent
                                                E2E receiver, overruns, the plant's counters, lockstep
  hil_checks.py fullcar-agree DIR SIM_REPORT    full-car HIL vs hps-sim (peak roll, seat Wk), 1e-3
                [--keys KEY...] [--corner-keys KEY...]  [other metrics; metrics of every corner]
  hil_checks.py failsafe DIR [--limit S]        neutral after the plant was killed
  hil_checks.py trigger SENSOR_DIR DEADLINE_DIR  hpsd's sensor-triggered cycle against the fixed
                                                rate on the same scenario: every sample starts a
                                                cycle, sample age at use p99 (<= 0.1 ms on the
                                                virtual clock, far below the fixed rate's), no
                                                overruns, the same command rate
  hil_checks.py dbc-decode DBC LOG...           every frame decodes with cantools
  hil_checks.py figures DIR                     the figures hps-report names (report.json) are
                                                in DIR, well-formed SVG, the quarter car's all there

Each prints the measured figures and exits nonzero when one is out of bounds.
"""
import argparse
import json
import os
import sys
import xml.etree.ElementTree as ET

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "hil"))
from e2e_oracle import FD_LENGTHS, counter_of, crc_ok, parse_frames  # noqa: E402
from hpsd_log import closing_summary  # noqa: E402

failures = []


def check(ok, what):
    print(("  ok    " if ok else "  FAIL  ") + what)
    if not ok:
        failures.append(what)


def load(path):
    with open(path) as f:
        return json.load(f)


def read_rc(path):
    try:
        return open(path).read().strip()
    except OSError:
        return None


def check_exit_codes(d):
    for name in ("hpsd", "plant"):
        rc = read_rc(f"{d}/{name}.rc")
        check(rc == "0", f"{name} exit code {rc} (0)")


def check_rate(m, name, rate, tol, min_span, emulated, base):
    """One message's rate within tol of rate over at least min_span; on the
    VM's wall clock judged against hpsd alone (base) when that fell short."""
    check(m is not None, f"{name} present")
    if m is None:
        return
    err = abs(m["rate_hz"] - rate) / rate
    check(m["span_s"] >= min_span, f"{name} span {m['span_s']:.2f} s >= {min_span} s")
    what = f"{name} rate {m['rate_hz']:.1f} Hz, {100 * err:.2f} % from {rate:.0f} Hz (limit {100 * tol:.0f} %)"
    if err <= tol or not emulated or base is None or base >= rate * (1 - tol):
        check(err <= tol, what)
    else:
        # The VM on the wall clock cannot give hpsd the rate (emulation):
        # judge against what hpsd alone got in the same boot, and say so.
        rel = m["rate_hz"] / base
        check(rel >= 1 - tol, f"{what}; EMULATION-LIMITED (--vm-clock host): hpsd alone got only {base:.1f} Hz here, the run reaches {100 * rel:.1f} % of that (limit {100 * (1 - tol):.0f} %)")


def check_plant_counters(plant, emulated):
    check(plant is not None and plant.get("completed"), "plant completed the scenario")
    if not plant:
        return
    b, tm = plant["bench"], plant["timing"]
    check(b["commands_rejected"] == 0, f"plant: valve commands rejected = {b['commands_rejected']}")
    check(b["command_timeouts"] == 0, f"plant: valve-driver command timeouts = {b['command_timeouts']}")
    check(b["commands_applied"] == b["steps"] and b["steps"] > 0,
          f"plant: {b['commands_applied']} of {b['steps']} steps applied a fresh valve command (all)")
    check(b["commands_superseded"] == 0, f"plant: commands superseded before a step applied them = {b['commands_superseded']}")
    stale = tm.get("stale_command_steps")
    check(stale == 0, f"plant: steps whose newest command arrived before the plant's previous sample went out = {stale} (0: each step applies the answer to the newest sample)")
    for k in ("overruns", "skipped"):
        what = f"plant: {k} = {tm[k]}"
        if emulated:
            print(f"  info  {what} (EMULATION-LIMITED, --vm-clock host: not judged)")
        else:
            check(tm[k] == 0, what)


def check_loop(d, r, period_s, max_overruns=None):
    """The lockstep, hpsd's sample ages, the controller's states; returns
    hpsd's closing summary."""
    # The ordering the HIL-vs-sim agreement rests on: hpsd ticks between the
    # plant's sample k and its next step, so each command answers the newest
    # sample and is applied one period after it, as in hps-sim.
    ls = r.get("lockstep")
    check(ls is not None, "lockstep section present")
    if ls:
        check(ls["intervals_without_command"] == 0 and ls["intervals_with_several_commands"] == 0,
              f"lockstep: of {ls['intervals']} sensor intervals, {ls['intervals_without_command']} without a valve command, "
              f"{ls['intervals_with_several_commands']} with several (0 and 0)")
        mx = ls["sample_age_max_s"]
        check(mx is not None and mx < period_s,
              f"lockstep: newest sample's age at each command p50 {1e6 * (ls['sample_age_p50_s'] or float('nan')):.0f} us, "
              f"max {1e6 * (mx or float('nan')):.0f} us (< one period, {1e6 * period_s:.0f} us)")
    h = closing_summary(f"{d}/hpsd.log")
    check(h is not None, "hpsd's closing summary in hpsd.log")
    if h:
        p50, fresh = h.get("age_p50_us", float("nan")), h.get("fresh_age_max_us", float("nan"))
        check(0 < p50 < 1e6 * period_s and 0 < fresh < 1e6 * period_s,
              f"hpsd: sample age at use p50 {p50:.0f} us, largest at first use {fresh:.0f} us (both inside the period, {1e6 * period_s:.0f} us)")
        print(f"  info  hpsd: {h.get('reused_samples', 0):.0f} Active cycles reused a sample (the last ones after the plant stopped)")
        print(f"  info  hpsd: cycle compute (wake-up to tick done) p50 {h.get('compute_p50_us', float('nan')):.1f} us, "
              f"p99 {h.get('compute_p99_us', float('nan')):.1f} us, max {h.get('compute_max_us', float('nan')):.1f} us; "
              f"{h.get('overruns', float('nan')):.0f} overruns")
        if max_overruns is not None:
            n = h.get("overruns", float("nan"))
            check(n <= max_overruns, f"hpsd: {n:.0f} cycle overruns (at most {max_overruns})")
    ctl = r["controller"]
    states = [s["state"] for s in ctl["state_changes"]]
    check("Active" in states, f"controller states {states} include Active")
    # Start-up: Init until the first valid sensor frames, no fail-safe blip.
    # A FailSafe before the first Active is right only when the plant's
    # frames were still missing at the end of hpsd's start-up grace
    # ([supervisor] startup_grace_s, 1 s), i.e. at least that long after
    # hpsd's first status frame (Init). The grace runs from hpsd's start
    # and that frame leaves at its first cycle, so a FailSafe at the end of
    # the grace (a plant that starts late, e.g. after building a long
    # two-track road) comes 1 s +- one period after it: the window is the
    # grace less one period.
    sc = ctl["state_changes"]
    if sc and sc[0]["state"] == "Init" and "Active" in states:
        before = sc[1:states.index("Active")]
        early = [s for s in before if s["t_s"] - sc[0]["t_s"] < 1.0 - period_s]
        check(not early, f"start-up: no FailSafe within the 1 s grace (less one period) before the first Active "
              f"({' -> '.join(s['state'] for s in sc[:states.index('Active') + 1])})")
    check(ctl["active_valve_commands"] > 0, f"{ctl['active_valve_commands']} active non-zero valve commands (loop closed)")
    return h


def run_context(a):
    r = load(f"{a.dir}/report.json")
    bus = r["bus"]
    clock = r.get("clock", "host")
    # Only the VM on the wall clock (--vm-clock host) may fall short of the
    # rate for reasons of the machine; on the virtual clock and on a real
    # host the rate is required as it is.
    emulated = r.get("mode") == "vm" and clock == "host"
    print(f"{a.dir}: {bus['frames']} frames ({r.get('mode')}, {clock} clock)")
    check_exit_codes(a.dir)
    check(bus["crc_errors"] == 0, f"CRC errors = {bus['crc_errors']}")
    check(bus["counter_errors"] == 0, f"counter errors = {bus['counter_errors']}")
    check(bus["unparsable_lines"] == 0, f"unparsable candump lines = {bus['unparsable_lines']}")
    base = (r.get("baseline") or {}).get("valve_rate_hz")
    if base is not None:
        print(f"  info  baseline: hpsd alone on this machine sends {base:.1f} Hz")
    return r, emulated, base


def cmd_run(a):
    r, emulated, base = run_context(a)
    msgs = r["bus"]["messages"]
    for name in ("CornerSensors0", "ValveCommand0"):
        check_rate(msgs.get(name), name, a.rate, a.tol, a.min_span, emulated, base)
    for name in ("StrutPressures0", "ControllerStatus"):
        m = msgs.get(name, {})
        print(f"  info  {name} rate {m.get('rate_hz', 0):.2f} Hz, {m.get('count', 0)} frames")
    plant = r["plant"]
    check_plant_counters(plant, emulated)
    check_loop(a.dir, r, 1.0 / a.rate, a.max_overruns)
    if a.final_stroke_mm is not None and plant:
        s_ref = plant.get("setpoint", {}).get("s_ref_m", 0.0)
        s = abs(plant["final"]["stroke_m"] - s_ref) * 1e3
        e = plant["metrics"]["levelling_error_m"] * 1e3
        check(s <= a.final_stroke_mm, f"final stroke |s - s_ref| = {s:.3f} mm <= {a.final_stroke_mm} mm (s_ref {1e3 * s_ref:.1f} mm)")
        check(e <= a.final_stroke_mm, f"levelling error (last 1 s) = {e:.3f} mm <= {a.final_stroke_mm} mm")


def fd_oracle(log):
    """The full car's FD frames in a candump log, checked by the
    independent receiver (hil/e2e_oracle.py), strictly (any lost frame
    counts): per ID, frames, CRC errors, counter errors (a counter not the
    previous + 1 mod 15), wrong format (classic on an FD ID) or length."""
    out = {name: {"frames": 0, "crc_errors": 0, "counter_errors": 0, "format_errors": 0, "length_errors": 0}
           for name, _ in FD_LENGTHS.values()}
    last = {}
    for _, i, data, fd in parse_frames(log):
        if i not in FD_LENGTHS:
            continue
        name, n = FD_LENGTHS[i]
        o = out[name]
        o["frames"] += 1
        if not fd:
            o["format_errors"] += 1
        elif len(data) != n:
            o["length_errors"] += 1
        elif not crc_ok(i, data):
            o["crc_errors"] += 1
        else:
            c = counter_of(data)
            if c > 14 or (i in last and c != (last[i] + 1) % 15):
                o["counter_errors"] += 1
            last[i] = c
    return out


def cmd_fullcar_run(a):
    r, emulated, base = run_context(a)
    msgs = r["bus"]["messages"]
    for name, rate in (("FdSensors", a.rate), ("ValveCommands", a.rate), ("VehicleDynamics", a.vehicle_rate)):
        check_rate(msgs.get(name), name, rate, a.tol, a.min_span, emulated, base)
    m = msgs.get("FullCarStatus", {})
    check(m.get("count", 0) > 0, f"FullCarStatus present: {m.get('count', 0)} frames, {m.get('rate_hz', 0):.2f} Hz")
    classic = [n for n in msgs if n.startswith(("CornerSensors", "ValveCommand", "StrutPressures", "ControllerStatus"))
               and n != "ValveCommands"]
    check(not classic, f"no one-corner (classic) message on the full car's bus: {classic or 'none'}")
    oracle = fd_oracle(f"{a.dir}/candump.log")
    for name, o in oracle.items():
        bad = {k: v for k, v in o.items() if k != "frames" and v}
        check(o["frames"] > 0 and not bad,
              f"independent E2E receiver: {name} {o['frames']} frames, errors {bad or 'none'} (CRC, counter, format, length: all 0)")
    plant = r["plant"]
    check(plant is not None and plant.get("car") == "full", "the plant ran the full car")
    check_plant_counters(plant, emulated)
    h = check_loop(a.dir, r, 1.0 / a.rate)
    clock = r.get("clock", "host")
    if clock == "virtual" or r.get("mode") == "host":
        ov = h.get("overruns") if h else None
        check(ov == 0, f"hpsd: overruns = {ov} ({clock} clock)")
        check(h is not None and h.get("skipped") == 0, f"hpsd: skipped = {h.get('skipped') if h else None}")
        ov_status = max((int.from_bytes(d[4:6], "little") for _, i, d, fd in parse_frames(f"{a.dir}/candump.log")
                         if i == 0x310 and fd and len(d) == 12), default=None)
        check(ov_status == 0, f"FullCarStatus: overruns reported on the bus, largest = {ov_status}")
    else:
        print(f"  info  overruns not judged on the {clock} clock (EMULATION-LIMITED)")
    if plant:
        vf = plant.get("vehicle_frames")
        steps = plant["bench"]["steps"]
        check(vf is not None and abs(vf - steps / 10) <= 1, f"plant: {vf} vehicle-dynamics frames in {steps} steps (one per 10)")


def cmd_agree(a):
    plant = load(f"{a.dir}/report.json")["plant"]
    hil = plant["metrics"]
    sim_report = load(a.sim_report)
    sim = next(r["metrics"] for r in sim_report["runs"] if r["name"] == a.variant)
    # The same stroke setpoint on both sides: the plant's (from hpsd's
    # config in the run) and the simulator's controller.
    s_hil = plant.get("setpoint", {}).get("s_ref_m")
    s_sim = sim_report["params"]["controller"]["control"]["setpoint_m"]
    check(s_hil is not None and s_hil == s_sim, f"stroke setpoint: HIL plant {s_hil} m, sim {s_sim} m (equal)")
    for key in ("wk_rms_m_s2", "stroke_peak_m"):
        h, s = hil[key], sim[key]
        d = abs(h - s) / abs(s)
        check(d <= a.tol, f"{key}: HIL {h:.9g}, sim {s:.9g}, relative difference {d:.2e} (limit {a.tol:.0e})")


def cmd_fullcar_agree(a):
    plant = load(f"{a.dir}/report.json")["plant"]
    hil = plant["metrics"]
    sim_report = load(a.sim_report)
    check(sim_report.get("car") == "full", f"{a.sim_report}: a full-car report (car = {sim_report.get('car')})")
    run = next((r for r in sim_report["runs"] if r["name"] == a.variant), None)
    check(run is not None, f"{a.sim_report}: variant {a.variant} present")
    if run is None:
        return
    sim = run["metrics"]
    can = sim_report["params"]["controller"].get("can", {})
    check(can.get("fd") is True and can.get("corners") == [0, 1, 2, 3],
          f"hps-sim ran the four-corner controller's configuration (can.fd {can.get('fd')}, corners {can.get('corners')})")
    for key in a.keys:
        h, s = hil[key], sim[key]
        d = abs(h - s) / abs(s) if s else float("inf")
        check(d <= a.tol, f"{key}: HIL {h:.9g}, sim {s:.9g}, relative difference {d:.2e} (limit {a.tol:.0e})")
    for key in a.info_keys:
        h, s = hil[key], sim[key]
        d = abs(h - s) / abs(s) if s else float("inf")
        print(f"  info  {key}: HIL {h:.9g}, sim {s:.9g}, relative difference {d:.2e} (not judged)")
    # Per corner (FL, FR, RL, RR), the keys asked for (e.g. stroke_peak_m).
    for key in a.corner_keys:
        for ch, cs in zip(hil["corners"], sim["corners"]):
            h, s = ch[key], cs[key]
            d = abs(h - s) / abs(s) if s else float("inf")
            check(d <= a.tol, f"{cs['corner']} {key}: HIL {h:.9g}, sim {s:.9g}, relative difference {d:.2e} "
                  f"(limit {a.tol:.0e})")


def cmd_failsafe(a):
    f = load(f"{a.dir}/report.json")["failsafe"]
    check(f is not None, "fail-safe section present")
    if f is None:
        return
    lat = f["neutral_latency_s"]
    check(lat is not None and lat <= a.limit, f"first neutral command {1e3 * (lat or float('nan')):.2f} ms after the last sensor frame (limit {1e3 * a.limit:.1f} ms)")
    fl = f["fault_status_latency_s"]
    # A supervisor state change puts a status frame on the bus in the same
    # cycle as the first neutral command.
    check(fl is not None and fl <= a.limit,
          f"status frame with FailSafe + FaultSensorTimeout {1e3 * (fl or float('nan')):.2f} ms after the last sensor frame (limit {1e3 * a.limit:.1f} ms)")
    if lat is not None and fl is not None:
        check(abs(fl - lat) <= 1e-3, f"the fault status and the first neutral command within one cycle of each other ({1e3 * (fl - lat):+.3f} ms)")
    rc = read_rc(f"{a.dir}/hpsd.rc")
    check(rc == "0", f"hpsd exit code {rc} after the plant was killed (0)")
    check(f["active_commands_after_neutral"] == 0, f"active commands after neutral = {f['active_commands_after_neutral']}")


def cmd_trigger(a):
    """The sensor-triggered run (SENSOR_DIR) beside the fixed-rate one
    (DEADLINE_DIR) of the same scenario, back to back in the same VM setup."""
    runs = {}
    for name, d in (("sensor", a.sensor_dir), ("deadline", a.deadline_dir)):
        r = load(f"{d}/report.json")
        h = closing_summary(f"{d}/hpsd.log")
        check(h is not None, f"{name}: hpsd's closing summary in {d}/hpsd.log")
        if h is None:
            return
        runs[name] = (r, h)
        msgs = r["bus"]["messages"]
        ls = r.get("lockstep") or {}
        print(f"  info  {name} ({r.get('mode')}, {r.get('kernel')} kernel, {r.get('clock')} clock): "
              f"{h['cycles']:.0f} cycles, {h.get('triggered', 0):.0f} started by a sample, {h['overruns']:.0f} overruns, "
              f"{h['skipped']:.0f} skipped; sample age at use p50 {h['age_p50_us']:.1f} us, p99 {h['age_p99_us']:.1f} us, "
              f"largest at first use {h['fresh_age_max_us']:.1f} us; wake-up late p99 {h['late_p99_us']:.1f} us, "
              f"max {h['late_max_us']:.1f} us; compute p50 {h['compute_p50_us']:.1f} us, p99 {h['compute_p99_us']:.1f} us; "
              f"valve commands {msgs['ValveCommand0']['rate_hz']:.1f} Hz; sensor frame to command on the bus "
              f"(candump) p50 {1e6 * (ls.get('sample_age_p50_s') or float('nan')):.1f} us, "
              f"max {1e6 * (ls.get('sample_age_max_s') or float('nan')):.1f} us")
    (rs, s), (rd, d) = runs["sensor"], runs["deadline"]
    sensors = rs["bus"]["messages"]["CornerSensors0"]["count"]
    check(abs(s.get("triggered", 0) - sensors) <= 2,
          f"sensor: {s.get('triggered', 0):.0f} cycles started by a sample, of {sensors} sensor frames on the bus (all but 2 at most)")
    check(d.get("triggered", 0) == 0, f"deadline: {d.get('triggered', 0):.0f} cycles started by a sample (0)")
    for name, h in (("sensor", s), ("deadline", d)):
        check(h["overruns"] == 0 and h["skipped"] == 0,
              f"{name}: {h['overruns']:.0f} overruns, {h['skipped']:.0f} skipped deadlines (0 and 0)")
    rate_s = rs["bus"]["messages"]["ValveCommand0"]["rate_hz"]
    rate_d = rd["bus"]["messages"]["ValveCommand0"]["rate_hz"]
    check(abs(rate_s / rate_d - 1) <= 0.01, f"valve command rate {rate_s:.1f} Hz against the fixed rate's {rate_d:.1f} Hz (within 1 %)")
    check(s["age_p99_us"] <= a.max_age_ratio * d["age_p99_us"],
          f"sample age at use p99 {s['age_p99_us']:.1f} us, at most {a.max_age_ratio} x the fixed rate's {d['age_p99_us']:.1f} us")
    if rs.get("clock") == "virtual":
        check(s["age_p99_us"] <= a.max_age_p99_us,
              f"sample age at use p99 {s['age_p99_us']:.1f} us on the virtual clock (at most {a.max_age_p99_us:.0f} us)")


def cmd_dbc_decode(a):
    import cantools

    db = cantools.database.load_file(a.dbc)
    for log in a.logs:
        n = bad = n_fd = 0
        with open(log) as fh:
            for line in fh:
                parts = line.split()
                if len(parts) < 3:
                    continue
                ident, _, data = parts[2].partition("#")
                # CAN FD: `ID##<flags digit><data>`.
                fd = data.startswith("#")
                if fd:
                    data = data[2:]
                n += 1
                n_fd += fd
                try:
                    msg = db.get_message_by_frame_id(int(ident, 16))
                    if msg.is_fd != fd:
                        raise ValueError(f"the DBC has it {'FD' if msg.is_fd else 'classic'}, the bus {'FD' if fd else 'classic'}")
                    db.decode_message(int(ident, 16), bytes.fromhex(data))
                except Exception as e:  # noqa: BLE001 - any failure is a failure
                    bad += 1
                    if bad <= 3:
                        print(f"  cannot decode {parts[2]}: {e}")
        check(n > 0 and bad == 0, f"{log}: {n} frames ({n_fd} CAN FD), {bad} do not decode with {a.dbc} (cantools, format checked)")


# What hps-report draws of a quarter-car run: hps-sim's ground-truth
# figures (hydropneumatic plant) and the bus's.
QUARTER_FIGURES = ["displacement.svg", "acceleration.svg", "gas_pressure.svg", "gas_stiffness.svg",
                   "damping.svg", "stroke_spool.svg", "bus_rates.svg", "sample_age.svg"]


def cmd_figures(a):
    r = load(f"{a.dir}/report.json")
    named = r.get("figures") or []
    check(named == a.expect, f"figures named: {', '.join(named)} ({len(a.expect)} expected)")
    check(not r.get("figure_problems"), f"figure problems: {r.get('figure_problems')}")
    for f in named:
        path = f"{a.dir}/{f}"
        try:
            root = ET.parse(path).getroot()
            ok, what = root.tag.endswith("svg"), f"root <{root.tag}>, {os.path.getsize(path)} bytes"
        except (OSError, ET.ParseError) as e:
            ok, what = False, str(e)
        check(ok, f"{f}: {what}")


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("dir")
    r.add_argument("--rate", type=float, default=1000.0)
    r.add_argument("--tol", type=float, default=0.03)
    r.add_argument("--min-span", type=float, default=5.0)
    r.add_argument("--final-stroke-mm", type=float)
    r.add_argument("--max-overruns", type=int, help="fail if hpsd's closing summary counts more cycle overruns")
    g = sub.add_parser("agree")
    g.add_argument("dir")
    g.add_argument("sim_report")
    g.add_argument("--variant", default="hydro-pid")
    # The HIL run and the simulation integrate the same plant on the same
    # frames: they differ only by float formatting of the log, ~1e-6.
    g.add_argument("--tol", type=float, default=1e-3)
    fr = sub.add_parser("fullcar-run")
    fr.add_argument("dir")
    fr.add_argument("--rate", type=float, default=1000.0)
    fr.add_argument("--vehicle-rate", type=float, default=100.0)
    fr.add_argument("--tol", type=float, default=0.03)
    fr.add_argument("--min-span", type=float, default=3.5)
    fg = sub.add_parser("fullcar-agree")
    fg.add_argument("dir")
    fg.add_argument("sim_report")
    fg.add_argument("--variant", default="active")
    fg.add_argument("--tol", type=float, default=1e-3)
    fg.add_argument("--keys", nargs="+", default=["roll_peak_deg", "wk_rms_seat_m_s2"], metavar="KEY",
                    help="the vehicle metrics compared (default: roll_peak_deg wk_rms_seat_m_s2)")
    fg.add_argument("--info-keys", nargs="+", default=[], metavar="KEY",
                    help="vehicle metrics whose difference is printed, not judged")
    fg.add_argument("--corner-keys", nargs="+", default=[], metavar="KEY",
                    help="also compare these metrics of every corner (e.g. stroke_peak_m dtl_rms)")
    f = sub.add_parser("failsafe")
    f.add_argument("dir")
    f.add_argument("--limit", type=float, default=0.020)
    t = sub.add_parser("trigger")
    t.add_argument("sensor_dir")
    t.add_argument("deadline_dir")
    t.add_argument("--max-age-p99-us", type=float, default=100.0)
    t.add_argument("--max-age-ratio", type=float, default=0.25)
    d = sub.add_parser("dbc-decode")
    d.add_argument("dbc")
    d.add_argument("logs", nargs="+")
    fi = sub.add_parser("figures")
    fi.add_argument("dir")
    fi.add_argument("--expect", nargs="+", default=QUARTER_FIGURES)
    a = p.parse_args()
    {"run": cmd_run, "agree": cmd_agree, "fullcar-run": cmd_fullcar_run, "fullcar-agree": cmd_fullcar_agree,
     "failsafe": cmd_failsafe, "trigger": cmd_trigger, "dbc-decode": cmd_dbc_decode,
     "figures": cmd_figures}[a.cmd](a)
    if failures:
        print(f"{len(failures)} check(s) failed")
        sys.exit(1)


if __name__ == "__main__":
    main()
