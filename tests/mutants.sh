#!/usr/bin/env bash
# Mutation testing of the safety layer (issue 13, "the opendbc standard"):
# cargo-mutants mutates the supervisor, the fault memory and the E2E
# protection one change at a time and runs the package's whole test set
# against each mutant. Every mutant that builds must make a test fail, or be
# listed in tests/mutants-equivalent.txt with the argument why it cannot
# change behaviour (see the top of that file for its format).
#
# Fails on: a missed mutant or a timeout not listed there; a listed entry
# that no longer occurs (a stale entry is an argument about code that has
# gone, and would silently excuse a new mutant that happens to share its
# key, so the list must be kept exact); a failed baseline (the unmutated
# tests must pass first, in the same build as the mutants).
#
#   tests/mutants.sh            run cargo-mutants, then compare
#   tests/mutants.sh --recheck  compare the last run's outcomes again (after
#                               editing the list), without running it
#
# Output under out/ci/mutants/: cargo-mutants' mutants.out/ (outcomes.json,
# one log per mutant), cargo-mutants.log and summary.txt. cargo-mutants is
# installed into ${HPS_CACHE:-~/.cache/hps}/tools if missing.
set -uo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root" || exit 2
export HPS_CACHE=${HPS_CACHE:-$HOME/.cache/hps}
tools=$HPS_CACHE/tools
cm=$tools/bin/cargo-mutants
out=out/ci/mutants
list=tests/mutants-equivalent.txt
files=(src/control/supervisor.rs src/control/faults.rs src/protocol/e2e.rs)
# The version the list's mutation texts were written against; another one
# may name or generate mutants differently.
version=27.1.0
recheck=0
for a in "$@"; do
    case $a in
        --recheck) recheck=1 ;;
        *) echo "tests/mutants.sh: unknown argument $a" >&2; exit 2 ;;
    esac
done
t0=$SECONDS
mkdir -p "$out"

if [ "$recheck" -eq 1 ]; then
    echo "tests/mutants.sh: --recheck: the outcomes of the last run, $out/mutants.out"
elif [ ! -x "$cm" ]; then
    echo "tests/mutants.sh: installing cargo-mutants $version into $tools (log: $out/install.log)"
    if ! cargo install --locked --root "$tools" --version "$version" cargo-mutants >"$out/install.log" 2>&1; then
        tail -20 "$out/install.log"
        echo "tests/mutants.sh: FAILED: cargo install cargo-mutants"
        exit 1
    fi
fi
if [ "$recheck" -eq 0 ]; then
    have=$("$cm" mutants --version | awk '{print $2}')
    [ "$have" = "$version" ] || echo "tests/mutants.sh: note: cargo-mutants $have, the list was written against $version"
fi

# -p hps, --test-workspace=false: mutants of the root package, tested with
# that package's tests (those below), not the HIL crate's.
# --profile mutants: the dev build without debug info (Cargo.toml); each
# mutant rebuilds only the hps crate and relinks its test binaries, so
# optimisation would cost more than the tests gain.
# -j 2: two build directories on the 2-core machine, so one mutant builds
# while the other's tests run (the unit tests wait on the clock in the rt
# tests). 164 mutants with the whole test set took 18.5-19.4 min in CI;
# with the test set below, 11.8 min (a fresh clone's tests/run.sh).
# --gitignore=true: do not copy target/ or out/ into the build directories.
# The baseline runs (the default): the unmutated tests must pass in the
# copied tree, and its test time sets the timeout.
args=(mutants --package hps --test-workspace=false --profile mutants -j 2
    --gitignore=true --no-shuffle --colors never --output "$out")
for f in "${files[@]}"; do args+=(--file "$f"); done
# The tests each mutant builds and runs: the library's unit tests and the
# integration tests that drive the core, the codec or hpsd's command line
# (no_alloc, car_no_alloc, protocol_props, protocol_dbc, cli), without the
# tests of parts these three files do not reach: the LQG's design numerics
# (control::lqg), the journald writer and sd_notify (rt::journal,
# rt::notify, sd_notify_crate), the config parser's fuzzing (config_props)
# and the doc tests. The targets go to every cargo call (--cargo-arg), so
# the build phase does not link the others either; the skips go to the
# test binaries. Measured: 2.4 s of tests and 2.9 s of build per mutant
# against 6.0 and 4.0 s with the whole set, the same 153 caught. Each of
# the left-out tests still runs in `cargo test --workspace`.
for t in --lib --test=no_alloc --test=car_no_alloc --test=protocol_props \
    --test=protocol_dbc --test=cli; do
    args+=("--cargo-arg=$t")
done
args+=(-- -- --skip control::lqg:: --skip rt::journal:: --skip rt::notify::)
rc=0
if [ "$recheck" -eq 0 ]; then
    echo "tests/mutants.sh: cargo mutants on ${files[*]} (log: $out/cargo-mutants.log)"
    "$cm" "${args[@]}" >"$out/cargo-mutants.log" 2>&1
    rc=$?
fi
# 0: all caught; 2: some missed; 3: some timed out. Anything else (1 usage
# or internal error, 4 the baseline failed) is a failure of the run itself.
case $rc in
    0 | 2 | 3) ;;
    *)
        tail -30 "$out/cargo-mutants.log"
        echo "tests/mutants.sh: FAILED: cargo mutants exited $rc (4: the unmutated tests fail)"
        exit 1
        ;;
esac

python3 - "$out/mutants.out/outcomes.json" "$list" "$((SECONDS - t0))" "${files[@]}" <<'EOF' | tee "$out/summary.txt"
import json
import sys
from collections import Counter

outcomes_path, list_path, elapsed_s, *files = sys.argv[1:]
KINDS = {"CaughtMutant": "caught", "MissedMutant": "missed",
         "Timeout": "timeout", "Unviable": "unviable"}


def squash(text):
    return " ".join(text.split())


def key_of(outcome, m, lines):
    """outcome | file | function | mutation | source line (see the list)."""
    fn = (m.get("function") or {}).get("function_name") or "-"
    name = m["name"]
    # name is "file:line:col: <mutation>[ in <function>]"
    mutation = name.split(": ", 1)[1]
    if fn != "-" and mutation.endswith(" in " + fn):
        mutation = mutation[: -len(" in " + fn)]
    line = m["span"]["start"]["line"]
    text = lines.get(m["file"], [])
    src = squash(text[line - 1]) if 0 < line <= len(text) else "?"
    return " | ".join([outcome, m["file"], fn, squash(mutation), src]), name


# The source as it is now: the run copied the tree when it started (with
# --recheck, the code must not have changed since the run).
lines = {f: open(f, encoding="utf-8").read().splitlines() for f in files}
data = json.load(open(outcomes_path))
per_file = {f: Counter() for f in files}
survivors = []  # (key, name)
baseline_ok = False
for o in data["outcomes"]:
    scen = o["scenario"]
    if scen == "Baseline":
        baseline_ok = o["summary"] == "Success"
        continue
    m = scen["Mutant"]
    kind = KINDS.get(o["summary"], o["summary"])
    per_file.setdefault(m["file"], Counter())[kind] += 1
    if kind in ("missed", "timeout"):
        survivors.append(key_of(kind, m, lines))

# The list: entries one a line, each after a comment block arguing it.
listed = {}
bad = []
comment = False
for n, raw in enumerate(open(list_path, encoding="utf-8"), 1):
    s = raw.strip()
    if not s:
        comment = False
        continue
    if s.startswith("#"):
        comment = True
        continue
    fields = [squash(x) for x in s.split(" | ", 4)]
    if len(fields) != 5 or fields[0] not in ("missed", "timeout"):
        bad.append(f"{list_path}:{n}: not 'missed|timeout | file | function | mutation | source': {s}")
    elif fields[1] not in files:
        bad.append(f"{list_path}:{n}: {fields[1]} is not one of the files mutated here")
    elif not comment:
        bad.append(f"{list_path}:{n}: no argument (comment lines) directly above: {s}")
    else:
        listed[" | ".join(fields)] = n

found = Counter(k for k, _ in survivors)
unlisted = [(k, name) for k, name in survivors if k not in listed]
stale = [(n, k) for k, n in listed.items() if k not in found]

total = Counter()
for f, c in per_file.items():
    total.update(c)
    print(f"{f}: {c['caught']} caught, {c['missed']} missed, "
          f"{c['timeout']} timeout, {c['unviable']} unviable")
for k, name in survivors:
    print(("listed:   " if k in listed else "SURVIVED: ") + name
          + ("" if k.startswith("missed") else " (timeout)"))
if unlisted:
    print(f"\n{len(unlisted)} survivor(s) not in {list_path}: add a test that kills "
          "each, or, only if it truly cannot change behaviour, this line with "
          "the argument in comment lines above it:")
    for k, _ in unlisted:
        print("    " + k)
for n, k in stale:
    print(f"STALE: {list_path}:{n} no longer occurs (killed, or the code changed: "
          f"delete it or re-argue it): {k}")
for b in bad:
    print("BAD: " + b)
if not baseline_ok:
    print("BAD: no successful baseline in the outcomes")

ok = not unlisted and not stale and not bad and baseline_ok
print(f"tests/mutants.sh: {total['caught']} caught, {total['missed']} missed, "
      f"{total['timeout']} timeout, {total['unviable']} unviable, "
      f"{len(survivors) - len(unlisted)} listed as equivalent, in {elapsed_s} s: "
      + ("ok" if ok else "FAILED"))
sys.exit(0 if ok else 1)
EOF
