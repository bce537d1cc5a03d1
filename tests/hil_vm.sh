#!/usr/bin/env bash
# HIL over real SocketCAN inside the VM: the closed loop on vcan0, rates, E2E,
# the plant's own counters and the lockstep phase, agreement with hps-sim
# (with the default and with a non-zero stroke setpoint), the fail-safe when
# the plant dies, the full car on CAN FD (step steer: FD rates, E2E, overruns,
# agreement with hps-sim), the sensor-triggered cycle against the fixed rate
# (sample age, overruns, rate, fail-safe), and hpsd's error for a missing interface. Figures go to out/ci/*/report.json.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
out="$root/out/ci"
rm -rf "$out"
mkdir -p "$out"
checks=(python3 tests/hil_checks.py)
rc=0
run() { echo "+ $*"; "$@" || rc=1; }

run hil/run.sh --vm --baseline 3 config/scenarios/offset-recovery.toml --out "$out/offset-recovery"
run "${checks[@]}" run "$out/offset-recovery" --final-stroke-mm 1

run hil/run.sh --vm --baseline 3 config/scenarios/paper.toml --out "$out/paper"
run "${checks[@]}" run "$out/paper"
# The figures hps-report drew and named (plant.csv and the bus).
run "${checks[@]}" figures "$out/paper"
# The same plant parameters as the VM run (its staged copy).
run target/release/hps-sim config/scenarios/paper.toml --variant hydro-pid \
    --params "$out/paper/in/config/plant.toml" --out "$out/paper-sim"
run "${checks[@]}" agree "$out/paper" "$out/paper-sim/report.json"

# A non-zero stroke setpoint (ride height raised 12 mm) on the paper road: hpsd, the plant's
# metrics and hps-sim all use it; the HIL run must agree with the simulation.
mkdir -p "$out/setpoint-cfg"
sed 's/^setpoint_m = .*/setpoint_m = 0.012        # raised ride height for this test/' config/hpsd.toml \
    > "$out/setpoint-cfg/hpsd.toml"
grep -q '^setpoint_m = 0.012 ' "$out/setpoint-cfg/hpsd.toml"
run hil/run.sh --vm --controller "$out/setpoint-cfg/hpsd.toml" config/scenarios/paper.toml --out "$out/setpoint"
run "${checks[@]}" run "$out/setpoint"
run target/release/hps-sim config/scenarios/paper.toml --variant hydro-pid \
    --config "$out/setpoint/in/config/hpsd.toml" --params "$out/setpoint/in/config/plant.toml" --out "$out/setpoint-sim"
run "${checks[@]}" agree "$out/setpoint" "$out/setpoint-sim/report.json"

# The LQG strategy (strategy = "lqg" with the shipped gains file) on the
# paper road: the loop, no cycle overruns, hpsd's cycle compute time, and
# agreement with hps-sim's hydro-lqg on the same staged files.
mkdir -p "$out/lqg-cfg"
sed 's/^strategy = "levelling" .*/strategy = "lqg"/' config/hpsd.toml > "$out/lqg-cfg/hpsd.toml"
cp config/lqg-quarter.toml "$out/lqg-cfg/"
grep -q '^strategy = "lqg"$' "$out/lqg-cfg/hpsd.toml"
run hil/run.sh --vm --controller "$out/lqg-cfg/hpsd.toml" config/scenarios/paper.toml --out "$out/lqg"
run "${checks[@]}" run "$out/lqg" --max-overruns 0
run target/release/hps-sim config/scenarios/paper.toml --variant hydro-lqg \
    --config "$out/lqg/in/config/hpsd.toml" --params "$out/lqg/in/config/plant.toml" --out "$out/lqg-sim"
# Agreement within the PID's 1e-3: the core counts the time between ticks
# in whole periods, so the VM's tick jitter does not reach the commands
# (measured 1.2e-14 on the Wk; README, "The LQG").
run "${checks[@]}" agree "$out/lqg" "$out/lqg-sim/report.json" --variant hydro-lqg

# The full car on CAN FD: hpsd's four-corner core (config/hpsd-fullcar.toml)
# and the full-car plant in a step steer (4 s); FD rates, the independent E2E
# receiver, overruns, and agreement with hps-sim's active variant on the same
# staged configuration and parameters.
run hil/run.sh --vm config/scenarios/step-steer.toml --out "$out/fullcar-step-steer"
run "${checks[@]}" fullcar-run "$out/fullcar-step-steer"
run target/release/hps-sim config/scenarios/step-steer.toml --variant active \
    --config "$out/fullcar-step-steer/in/config/hpsd.toml" --params "$out/fullcar-step-steer/in/config/plant.toml" \
    --out "$out/fullcar-step-steer-sim"
run "${checks[@]}" fullcar-agree "$out/fullcar-step-steer" "$out/fullcar-step-steer-sim/report.json"

# The full car's LQG (config/hpsd-fullcar-lqg.toml: the per-corner design
# config/lqg-fullcar.toml at every corner, the modal levelling and
# feed-forward above it) on the two-track class C road at 20 m/s, cut to
# 10 s for the suite's time: the full-car checks (0 overruns on the virtual
# clock, compute p50/p99 printed) and agreement with hps-sim on the staged
# files within the PID's 1e-3 (the issue's goal is 5e-2) on the seat and CG
# Wk and every corner's peak stroke and DTL: the core counts the time
# between ticks in whole periods, so the run is hps-sim's to float rounding
# (README, "The full car's LQG": 1.9e-15 on the seat Wk over the whole 30 s
# road). The peak roll and pitch are printed, not judged.
mkdir -p "$out/fullcar-lqg-cfg"
sc="$out/fullcar-lqg-cfg/iso8608-c-20ms-two-track-10s.toml"
sed -e 's/^duration_s = .*/duration_s = 10.0/' -e 's/^name = .*/name = "iso8608-c-20ms-two-track-10s"/' \
    -e 's/, 30 s"$/, 10 s"/' config/scenarios/iso8608-c-20ms-two-track.toml > "$sc"
grep -q '^duration_s = 10.0$' "$sc"
run hil/run.sh --vm --controller config/hpsd-fullcar-lqg.toml "$sc" --out "$out/fullcar-lqg"
run "${checks[@]}" fullcar-run "$out/fullcar-lqg"
run target/release/hps-sim "$sc" --variant active \
    --config "$out/fullcar-lqg/in/config/hpsd.toml" --params "$out/fullcar-lqg/in/config/plant.toml" --out "$out/fullcar-lqg-sim"
run "${checks[@]}" fullcar-agree "$out/fullcar-lqg" "$out/fullcar-lqg-sim/report.json" \
    --keys wk_rms_seat_m_s2 wk_rms_cg_m_s2 --corner-keys stroke_peak_m dtl_rms --info-keys roll_peak_deg pitch_peak_deg

run hil/run.sh --vm --kill-plant-at 5 config/scenarios/paper.toml --out "$out/kill-plant"
run "${checks[@]}" failsafe "$out/kill-plant" --limit 0.020

# The sensor-triggered cycle ([cycle] trigger = "sensor") on the paper road,
# beside the fixed-rate run above ($out/paper, same VM setup): every sensor
# frame starts a cycle, the sample age at use p99 at most 0.1 ms on the
# virtual clock and a quarter of the fixed rate's, no overruns, the same
# command rate, agreement with hps-sim; and the fail-safe when the plant dies.
mkdir -p "$out/sensor-trigger-cfg"
sed 's/^trigger = "deadline" /trigger = "sensor"   /' config/hpsd.toml > "$out/sensor-trigger-cfg/hpsd.toml"
grep -q '^trigger = "sensor" ' "$out/sensor-trigger-cfg/hpsd.toml"
run hil/run.sh --vm --controller "$out/sensor-trigger-cfg/hpsd.toml" config/scenarios/paper.toml --out "$out/sensor-trigger"
run "${checks[@]}" run "$out/sensor-trigger" --max-overruns 0
run "${checks[@]}" trigger "$out/sensor-trigger" "$out/paper"
run target/release/hps-sim config/scenarios/paper.toml --variant hydro-pid \
    --config "$out/sensor-trigger/in/config/hpsd.toml" --params "$out/sensor-trigger/in/config/plant.toml" --out "$out/sensor-trigger-sim"
run "${checks[@]}" agree "$out/sensor-trigger" "$out/sensor-trigger-sim/report.json"
run hil/run.sh --vm --controller "$out/sensor-trigger-cfg/hpsd.toml" --kill-plant-at 5 config/scenarios/paper.toml \
    --out "$out/sensor-trigger-kill-plant"
run "${checks[@]}" failsafe "$out/sensor-trigger-kill-plant" --limit 0.020
# The full car's step steer on trigger = "sensor" (the FD sensor frame starts
# the cycle, which waits for the vehicle-dynamics frame of its period): its
# checks and agreement with hps-sim as for the fixed rate.
mkdir -p "$out/fullcar-sensor-trigger-cfg"
{ cat config/hpsd-fullcar.toml; printf '\n[cycle]\ntrigger = "sensor"\n'; } > "$out/fullcar-sensor-trigger-cfg/hpsd.toml"
run hil/run.sh --vm --controller "$out/fullcar-sensor-trigger-cfg/hpsd.toml" config/scenarios/step-steer.toml \
    --out "$out/fullcar-sensor-trigger"
run "${checks[@]}" fullcar-run "$out/fullcar-sensor-trigger"
run target/release/hps-sim config/scenarios/step-steer.toml --variant active \
    --config "$out/fullcar-sensor-trigger/in/config/hpsd.toml" --params "$out/fullcar-sensor-trigger/in/config/plant.toml" \
    --out "$out/fullcar-sensor-trigger-sim"
run "${checks[@]}" fullcar-agree "$out/fullcar-sensor-trigger" "$out/fullcar-sensor-trigger-sim/report.json"

# A missing interface in a kernel that has CAN: one line naming it and the
# commands that create it, nonzero exit.
share="$out/missing-iface"
mkdir -p "$share"
cp config/hpsd.toml "$share/"
cat > "$share/guest.sh" <<'GUEST'
#!/bin/sh
hpsd --config /share/hpsd.toml --interface vcan9 2> /share/stderr.txt
echo $? > /share/hpsd.rc
exit 0
GUEST
run hil/vm/run-vm.sh --share "$share" --timeout 300 --bin target/release/hpsd
if [ -f "$share/hpsd.rc" ]; then
    code=$(cat "$share/hpsd.rc")
    lines=$(wc -l < "$share/stderr.txt")
    echo "  hpsd --interface vcan9 in the VM: exit $code, $lines line(s): $(cat "$share/stderr.txt")"
    if [ "$code" -eq 0 ] || [ "$lines" -ne 1 ] || ! grep -q 'ip link add dev vcan9 type vcan' "$share/stderr.txt" \
        || grep -q panicked "$share/stderr.txt"; then
        echo "  FAIL  missing-interface message"; rc=1
    else
        echo "  ok    missing-interface message"
    fi
else
    echo "  FAIL  missing-interface guest did not run"; rc=1
fi

# Every frame of every log decodes against the DBC with an independent decoder.
py="${HPS_CACHE:-$HOME/.cache/hps}/venv/bin/python"
[ -x "$py" ] || tests/cantools_crosscheck.sh >/dev/null
run "$py" tests/hil_checks.py dbc-decode config/hps.dbc "$out"/*/candump.log
exit $rc
