#!/usr/bin/env python3
"""hil/bench.sh's figures: parsing the parts, assembling DIR/perf.json,
checking it is complete, rendering the README's table.

  perf.py footprint DIR --kernel K   DIR/footprint.txt + hpsd logs -> DIR/footprint.json
  perf.py assemble DIR               DIR's parts -> DIR/perf.json
  perf.py check FILE                 every expected figure present, numbers
                                     finite, ratio = value / floor, met as the
                                     goal says; the figures are not judged
  perf.py render FILE                the README's tables (markdown) from FILE
  perf.py readme FILE README         README's "## Performance against the
                                     floors" tables equal `render FILE`

A figure of perf.json:
  {"section", "what", "value", "unit",
   "floor": the reference of the same run (or the goal's own value),
   "floor_what": what the floor is,
   "ratio": value / floor,
   "goal": {"ratio_max": x} or {"ratio_min": x} or null (a scaling figure
           with no goal: the ratio is the figure),
   "met": ratio within the goal, or null without a goal}
"""
import argparse
import json
import math
import os
import platform
import re
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from hpsd_log import closing_summary, fields  # noqa: E402


# ---------------------------------------------------------------- footprint

def footprint(d, kernel):
    """DIR/footprint.txt (one `name key=value ...` line per run) -> a dict."""
    runs = {}
    for line in open(f"{d}/footprint.txt"):
        name, _, rest = line.partition(" ")
        f = fields(rest)
        wall_s = f["t1_s"] - f["t0_s"]
        cpu_s = (f["cpu1_ns"] - f["cpu0_ns"]) * 1e-9
        runs[name] = {
            "window_s": wall_s,
            "cpu_s": cpu_s,
            "cpu_fraction": cpu_s / wall_s,
            "cpu_fraction_ticks": (f["ticks1"] - f["ticks0"]) / f["clk_tck"] / wall_s,
            "rss_max_kib": f["rss_max_kb"],
            "hwm_kib": f["hwm_kb"],
            "vmlck_kib": f["vmlck_kb"],
            "threads": f["threads"],
        }
    for name in ("one", "four", "locked"):
        if name in runs:
            s = closing_summary(f"{d}/{name}/hpsd.log") or {}
            runs[name]["summary"] = s
            if s.get("cycles"):
                runs[name]["cpu_per_cycle_us"] = runs[name]["cpu_s"] / runs[name]["window_s"] * 1e6 / 1000.0
    r = {"what": "hpsd's resident memory and CPU time at 1 kHz in the VM (virtual clock) beside cyclictest's, "
         "one corner and four, four also with lock_memory = true", "kernel": kernel, "runs": runs}
    json.dump(r, open(f"{d}/footprint.json", "w"), indent=2)
    for name, x in runs.items():
        print(f"{name:10s} RSS max {x['rss_max_kib']:6.0f} KiB  HWM {x['hwm_kib']:6.0f} KiB  locked {x['vmlck_kib']:6.0f} KiB  "
              f"threads {x['threads']:.0f}  CPU {100 * x['cpu_fraction']:5.2f} % of a core "
              f"(ticks {100 * x['cpu_fraction_ticks']:5.2f} %)"
              + (f"  compute p99 {x['summary'].get('compute_p99_us', float('nan')):.1f} us" if "summary" in x else ""))
    return r



# ---------------------------------------------------------------- machine

def machine(short):
    """The host's facts, printed as JSON (bench.sh writes DIR/machine.json)."""
    cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), "?")
    def git(*args):
        try:
            return subprocess.run(["git", "-C", ROOT, *args], capture_output=True, text=True, check=True).stdout.strip()
        except (OSError, subprocess.CalledProcessError):
            return None

    m = {
        "cpu_model": cpu,
        "cpus": os.cpu_count(),
        "host_kernel": platform.release(),
        "load_average_at_start": [float(x) for x in open("/proc/loadavg").read().split()[:3]],
        "vm_clock": "virtual (QEMU -icount shift=0: 1 ns of guest time per guest instruction, 1 vCPU)",
        "commit": git("rev-parse", "HEAD"),
        "worktree_clean": git("status", "--porcelain") == "",
        "short": bool(int(short)),
    }
    json.dump(m, sys.stdout, indent=2)
    print()


# ---------------------------------------------------------------- assemble

_PLANT = re.compile(r"^\s*(\S+): +([0-9.]+)× real time, +([0-9.]+) ns per 1 ms step wall .*"
                    r"thread CPU ([0-9.]+) ns per step \(([0-9.]+)×\)")


def plant_bench(path):
    """The one plant line of a `cargo bench --bench plant` output. The figures
    are the thread-CPU ones: on a shared host the wall clock also counts the
    time the bench was descheduled (both are kept in perf.json's raw part)."""
    for line in open(path):
        m = _PLANT.match(line)
        if m:
            return {"name": m[1], "x_real_time_wall": float(m[2]), "wall_ns_per_step": float(m[3]),
                    "cpu_ns_per_step": float(m[4]), "x_real_time_cpu": float(m[5]), "line": line.strip()}
    raise SystemExit(f"perf.py: no plant line in {path}")


def runs_per_s(*paths):
    """`runs elapsed_s` lines of bench.sh's loop_runs: runs per second, summed over parallel loops."""
    total = 0.0
    for p in paths:
        n, t = open(p).read().split()
        total += int(n) / float(t)
    return total


def kernel_of(log):
    """The guest kernel run-vm.sh booted (its `booting VERSION` line)."""
    for line in open(log):
        m = re.search(r"run-vm: booting (\S+)", line)
        if m:
            return m[1]
    return None


def vm_wall_s(log):
    """The wall-clock seconds of run-vm.sh's boot (its `wall Ns` line), None if absent."""
    for line in open(log):
        m = re.search(r"run-vm: guest.sh exit status .* wall ([0-9.]+)s", line)
        if m:
            return float(m[1])
    return None


def figure(section, what, value, unit, floor, floor_what, goal=None):
    """One figure; goal: None, ("max", x) or ("min", x) on the ratio."""
    ratio = value / floor
    g = None if goal is None else {f"ratio_{goal[0]}": goal[1]}
    met = None if goal is None else (ratio <= goal[1] if goal[0] == "max" else ratio >= goal[1])
    return {"section": section, "what": what, "value": value, "unit": unit, "floor": floor,
            "floor_what": floor_what, "ratio": ratio, "goal": g, "met": met}


def assemble(d):
    """DIR's parts -> DIR/perf.json."""
    f = {}
    for k in KERNELS:
        v = json.load(open(f"{d}/vm-{k}/perf-vm.json"))
        w = v["wakeup_lateness"]
        ct, alone = w["cyclictest"], w["hpsd_alone"]
        for q, goal in (("p50", None), ("p99", ("max", 1.2)), ("max", ("max", 2.0))):
            f[f"wakeup_{q}_{k}"] = figure(
                "1", f"wake-up lateness {q}, hpsd alone at 1 kHz, {k} kernel", alone[f"{q}_us"], "µs",
                ct[f"{q}_us"], f"cyclictest's {q}, same boot", goal)
        rx = v["reaction"]
        refl = rx["reflector"]["p99_us"]
        f[f"reaction_sensor_p99_{k}"] = figure(
            "2", f"sensor frame → command p99, trigger = \"sensor\", {k} kernel", rx["hpsd_sensor"]["p99_us"], "µs",
            refl, "bare C reflector's p99, same boot", ("max", 2.0))
        f[f"reaction_deadline_p99_{k}"] = figure(
            "2", f"sensor frame → command p99, trigger = \"deadline\", {k} kernel", rx["hpsd_deadline"]["p99_us"],
            "µs", refl, "bare C reflector's p99, same boot")
        f[f"sample_age_p99_sensor_{k}"] = figure(
            "2", f"sample age at use p99, trigger = \"sensor\", {k} kernel", v["hpsd_summary"]["sensor"]["age_p99_us"],
            "µs", 100.0, "goal 0.1 ms", ("max", 1.0))
    q = plant_bench(f"{d}/host/plant-HydroCar.txt")
    full = plant_bench(f"{d}/host/plant-FullCar.txt")
    f["plant_speed_quarter"] = figure("3", "quarter car (HydroCar) speed, 1 ms steps, thread CPU", q["x_real_time_cpu"],
                                      "× real time", 1000.0, "goal 1000×", ("min", 1.0))
    f["plant_speed_full"] = figure("3", "full car (FullCar) speed, 1 ms steps, thread CPU", full["x_real_time_cpu"],
                                   "× real time", 250.0, "goal 250×", ("min", 1.0))
    fp = json.load(open(f"{d}/footprint/footprint.json"))["runs"]
    ct = fp["cyclictest"]
    for n, label in (("one", "one corner"), ("four", "four corners")):
        f[f"rss_{n}"] = figure("4", f"hpsd resident memory (VmHWM) at 1 kHz, {label}, with the plant",
                               fp[n]["hwm_kib"] / 1024.0, "MiB", 8.0, "goal 8 MiB", ("max", 1.0))
        f[f"cpu_{n}"] = figure("4", f"hpsd CPU at 1 kHz, {label}, with the plant (all threads)",
                               100.0 * fp[n]["cpu_fraction"], "% of a core", 100.0 * ct["cpu_fraction"],
                               "cyclictest -m -p 50 -i 1000, same boot")
    f["rss_four_locked"] = figure("4", "hpsd resident memory (VmHWM) at 1 kHz, four corners, lock_memory = true (mlockall)",
                                  fp["locked"]["hwm_kib"] / 1024.0, "MiB", 8.0, "goal 8 MiB", ("max", 1.0))
    f["compute_p99_four"] = figure("4", "cycle compute p99, four corners (scaling)",
                                   fp["four"]["summary"]["compute_p99_us"], "µs",
                                   fp["one"]["summary"]["compute_p99_us"], "the same, one corner")
    f["plant_cost_four"] = figure("4", "plant cost per 1 ms step, full car, thread CPU (scaling)", full["cpu_ns_per_step"],
                                  "ns", q["cpu_ns_per_step"], "the same, quarter car")
    f["sim_runs_2cores"] = figure("4", "hps-sim runs per second (paper road, hydro-pid), 2 cores (scaling)",
                                  runs_per_s(f"{d}/host/sim-2core-0.txt", f"{d}/host/sim-2core-1.txt"), "runs/s",
                                  runs_per_s(f"{d}/host/sim-1core.txt"), "the same, 1 core")
    f["tune_runs_2cores"] = figure("4", "hps-tune runs per second (lqg-quick: 8 simulations), 2 cores (scaling)",
                                   runs_per_s(f"{d}/host/tune-2core.txt"), "runs/s",
                                   runs_per_s(f"{d}/host/tune-1core.txt"), "the same, 1 core")
    m = json.load(open(f"{d}/machine.json"))
    m["guest_kernels"] = {k: kernel_of(f"{d}/vm-{k}.log") for k in KERNELS}
    m["footprint_kernel"] = kernel_of(f"{d}/footprint.log")
    m["vm_boot_wall_s"] = {**{f"vm-{k}": vm_wall_s(f"{d}/vm-{k}.log") for k in KERNELS},
                           "footprint": vm_wall_s(f"{d}/footprint.log")}
    m["load_average"] = {p: [float(x) for x in open(f"{d}/host/{p}.load").read().split()] for p in ("sim", "tune")}
    r = {
        "what": "hil/bench.sh: every performance figure beside its floor (a reference measured in the same run) "
                "or its goal; ratio = value / floor; met: the ratio within the goal (null: a figure without a goal)",
        "machine": m,
        # The repository's own path is left out: the commands run from its root.
        "commands": [c.replace(ROOT + "/", "").rstrip() for c in open(f"{d}/commands.txt").read().splitlines()],
        "figures": f,
        "raw": {"plant": {"quarter": q, "full": full}, "footprint": fp},
    }
    json.dump(r, open(f"{d}/perf.json", "w"), indent=2, ensure_ascii=False)
    print(f"wrote {d}/perf.json")


KERNELS = ("rt", "stock")
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXPECTED = [f"{x}_{k}" for x in ("wakeup_p50", "wakeup_p99", "wakeup_max") for k in KERNELS] + [
    f"{x}_{k}" for x in ("reaction_sensor_p99", "reaction_deadline_p99", "sample_age_p99_sensor") for k in KERNELS] + [
    "plant_speed_quarter", "plant_speed_full", "rss_one", "rss_four", "rss_four_locked", "cpu_one", "cpu_four", "compute_p99_four",
    "plant_cost_four", "sim_runs_2cores", "tune_runs_2cores"]
MACHINE = ("cpu_model", "cpus", "host_kernel", "vm_clock", "commit", "guest_kernels", "footprint_kernel")


# ---------------------------------------------------------------- check

def check(path):
    """Problems of perf.json's form (not of its figures): a list of strings."""
    try:
        r = json.load(open(path))
    except (OSError, ValueError) as e:
        return [f"{path}: {e}"]
    bad = []
    m = r.get("machine") or {}
    bad += [f"machine.{k} missing" for k in MACHINE if m.get(k) in (None, "", {})]
    bad += [f"machine.guest_kernels.{k} missing" for k in KERNELS if not (m.get("guest_kernels") or {}).get(k)]
    if not r.get("commands"):
        bad.append("no commands")
    figs = r.get("figures") or {}
    bad += [f"figure {k} missing" for k in EXPECTED if k not in figs]
    bad += [f"figure {k} not expected" for k in figs if k not in EXPECTED]
    for k, x in figs.items():
        for field in ("section", "what", "unit", "floor_what"):
            if not isinstance(x.get(field), str) or not x[field]:
                bad.append(f"{k}.{field} missing")
        nums = {n: x.get(n) for n in ("value", "floor", "ratio")}
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in nums.values()):
            bad.append(f"{k}: value, floor, ratio must be finite numbers: {nums}")
            continue
        if nums["floor"] <= 0:
            bad.append(f"{k}: floor {nums['floor']} is not positive")
            continue
        if not math.isclose(nums["ratio"], nums["value"] / nums["floor"], rel_tol=1e-9):
            bad.append(f"{k}: ratio {nums['ratio']} is not value / floor = {nums['value'] / nums['floor']}")
        g = x.get("goal", "absent")
        if g is None:
            if x.get("met") is not None:
                bad.append(f"{k}: met without a goal")
        elif isinstance(g, dict) and len(g) == 1 and next(iter(g)) in ("ratio_max", "ratio_min") \
                and isinstance(next(iter(g.values())), (int, float)):
            (kind, lim), = g.items()
            want = nums["ratio"] <= lim if kind == "ratio_max" else nums["ratio"] >= lim
            if x.get("met") is not want:
                bad.append(f"{k}: met is {x.get('met')}, the ratio {nums['ratio']:.4g} against {kind} {lim} says {want}")
        else:
            bad.append(f"{k}: goal must be null or {{ratio_max|ratio_min: number}}, is {g}")
    return bad


# ---------------------------------------------------------------- render

BEGIN = "<!-- perf-table: generated by `python3 hil/perf.py render hil/figures/perf.json` -->"
END = "<!-- perf-table end -->"


def num(v):
    """A figure's number, three significant digits (whole numbers from 100)."""
    if v == 0:
        return "0"
    if abs(v) >= 100:
        return f"{v:,.0f}".replace(",", " ")
    return f"{v:.3g}"


def render(r):
    """The README's table, markdown lines (BEGIN and END included)."""
    m = r["machine"]
    gk = m["guest_kernels"]
    lines = [BEGIN, "",
             f"Host: {m['cpu_model']}, {m['cpus']} CPUs, Linux {m['host_kernel']}; VM: {m['vm_clock']}, "
             f"guest kernels {gk['rt']} (rt) and {gk['stock']} (stock); commit {str(m['commit'])[:12]}"
             + ("" if m.get("worktree_clean") else " with local changes") + ".", "",
             "| § | figure | value | floor or goal | ratio | goal | met |",
             "|---|---|---|---|---|---|---|"]
    for k in EXPECTED:
        x = r["figures"][k]
        g = x["goal"]
        goal = "" if g is None else (f"≤ {g['ratio_max']:g}" if "ratio_max" in g else f"≥ {g['ratio_min']:g}")
        met = "" if x["met"] is None else ("yes" if x["met"] else "**no**")
        lines.append(f"| {x['section']} | {x['what']} | {num(x['value'])} {x['unit']} | {num(x['floor'])} {x['unit']} "
                     f"({x['floor_what']}) | {x['ratio']:.3g} | {goal} | {met} |")
    lines += ["", END]
    return lines


def readme_block(path):
    """The lines from BEGIN to END in the README's performance section."""
    text = open(path).read().splitlines()
    try:
        sec = text.index("## Performance against the floors")
        a = text.index(BEGIN, sec)
        b = text.index(END, a)
    except ValueError:
        return None
    return text[a:b + 1]


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    f = sub.add_parser("footprint")
    f.add_argument("dir")
    f.add_argument("--kernel", required=True)
    sub.add_parser("machine").add_argument("--short", default="0")
    sub.add_parser("assemble").add_argument("dir")
    sub.add_parser("check").add_argument("file")
    sub.add_parser("render").add_argument("file")
    rd = sub.add_parser("readme")
    rd.add_argument("file")
    rd.add_argument("readme")
    a = p.parse_args()
    if a.cmd == "footprint":
        footprint(a.dir, a.kernel)
    elif a.cmd == "machine":
        machine(a.short)
    elif a.cmd == "assemble":
        assemble(a.dir)
    elif a.cmd == "check":
        bad = check(a.file)
        for b in bad:
            print(f"perf.py check: {b}", file=sys.stderr)
        if bad:
            sys.exit(1)
        print(f"perf.py check: {a.file} complete ({len(EXPECTED)} figures)")
    elif a.cmd == "render":
        bad = check(a.file)
        if bad:
            sys.exit("perf.py render: " + a.file + " is incomplete: " + "; ".join(bad))
        print("\n".join(render(json.load(open(a.file)))))
    elif a.cmd == "readme":
        bad = check(a.file)
        if bad:
            sys.exit("perf.py readme: " + a.file + " is incomplete: " + "; ".join(bad))
        want = render(json.load(open(a.file)))
        have = readme_block(a.readme)
        if have is None:
            sys.exit(f"perf.py readme: {a.readme} has no table between {BEGIN!r} and {END!r} "
                     "in its section \"## Performance against the floors\"")
        if have != want:
            import difflib
            sys.stderr.write("\n".join(difflib.unified_diff(have, want, "README", "render", lineterm="")) + "\n")
            sys.exit(f"perf.py readme: {a.readme}'s table differs from `perf.py render {a.file}` (diff above)")
        print(f"perf.py readme: {a.readme}'s table is {a.file}'s")


if __name__ == "__main__":
    main()
