#!/usr/bin/env bash
# Instructions per bond update of the engine's two passes, counted by
# valgrind's cachegrind while `pericell bench` runs on one thread:
#   benches/instructions.sh [PACKING]       (default examples/packing-2000.txt)
# Environment: STEPS (default 200), PERICELL (default target/release/pericell),
# MIX=1 to print each pass's instructions by class too (arithmetic, loads,
# stores, shuffles, control: benches/instruction_mix.py; a second run under
# callgrind, which needs objdump from binutils).
#
# The count is exact and repeats to the instruction from run to run, where
# wall-clock rates on a shared machine scatter by ±20 %: use it to compare
# two builds of the bond and particle passes. It is not a time; divide the
# cycles per bond of a timed `pericell bench` by it for the instructions per
# cycle. Needs valgrind (Debian: apt-get install valgrind) and a release
# build (cargo build --release -p pericell); takes about ten seconds on the
# bundled cell.
set -euo pipefail
cd "$(dirname "$0")/.."
steps="${STEPS:-200}"
pericell="${PERICELL:-target/release/pericell}"
packing="${1:-examples/packing-2000.txt}"
command -v valgrind >/dev/null || { echo "valgrind not found: apt-get install valgrind" >&2; exit 1; }
[ "${MIX:-0}" != 1 ] || command -v objdump >/dev/null || { echo "objdump not found (MIX=1): apt-get install binutils" >&2; exit 1; }
[ -x "$pericell" ] || { echo "$pericell not found: cargo build --release -p pericell" >&2; exit 1; }
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
valgrind -q --log-file="$out/valgrind.log" --tool=cachegrind --cache-sim=no --cachegrind-out-file="$out/cg" \
    "$pericell" bench --packing "$packing" --threads 1 --steps "$steps" --json >"$out/bench.json"
cg_annotate "$out/cg" >"$out/annotated"
python3 - "$out/bench.json" "$out/annotated" <<'EOF'
import json, re, sys
cases = json.load(open(sys.argv[1]))["cases"]
updates = sum(c["bonds"] * c["steps"] for c in cases)
# The file:function summary: "count (share) file:function", one line per
# source file a function's instructions come from (inlined code).
passes = {"bond pass": "bond_chunk", "particle pass": "particle_chunk"}
counts = dict.fromkeys(passes, 0)
total = 0
section = False
for line in open(sys.argv[2]):
    if "file:function" in line:
        section = True
        continue
    m = re.match(r"\s*([\d,]+) \(", line)
    if "PROGRAM TOTALS" in line and m:
        total = int(m.group(1).replace(",", ""))
    if section and line.startswith("--") and any(counts.values()):
        break
    if section and m:
        n = int(m.group(1).replace(",", ""))
        # The function after the file (`….rs:crate::…::bond_chunk::avx2`).
        function = line.split(".rs:", 1)[-1]
        for name, key in passes.items():
            if key in function:
                counts[name] += n
print(f"{cases[0]['packing']}: {cases[0]['bonds']} bonds, {updates} bond updates "
      f"({len(cases)} cases × {cases[0]['steps']} steps)")
for name, n in counts.items():
    print(f"{name:<14} {n / updates:8.1f} instructions per bond update")
print(f"{'whole run':<14} {total / updates:8.1f} (setup included)")
EOF
if [ "${MIX:-0}" = 1 ]; then
    valgrind -q --log-file="$out/callgrind.log" --tool=callgrind --dump-instr=yes --callgrind-out-file="$out/callgrind" \
        "$pericell" bench --packing "$packing" --threads 1 --steps "$steps" --json >"$out/bench-mix.json"
    updates="$(python3 -c 'import json, sys; print(sum(c["bonds"] * c["steps"] for c in json.load(open(sys.argv[1]))["cases"]))' "$out/bench-mix.json")"
    python3 benches/instruction_mix.py "$out/callgrind" "$pericell" "$updates"
fi
