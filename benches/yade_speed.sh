#!/usr/bin/env bash
# pericell against YADE, per core, on the same packing file and the same
# bond model (YADE's CPM; pericell's yade-cpm family), in one run:
#   benches/yade_speed.sh [PACKING…]       (default examples/packing-2000.txt)
# Environment: STEPS (default 500), PERICELL (default target/release/pericell).
# Needs YADE (Debian: apt-get install yade, 2023.02a) and a release build
# (cargo build --release -p pericell). Both codes run on one thread.
set -euo pipefail
cd "$(dirname "$0")/.."
steps="${STEPS:-500}"
pericell="${PERICELL:-target/release/pericell}"
command -v yade >/dev/null || { echo "yade not found: apt-get install yade" >&2; exit 1; }
[ -x "$pericell" ] || { echo "$pericell not found: cargo build --release -p pericell" >&2; exit 1; }
[ $# -gt 0 ] || set -- examples/packing-2000.txt
printf '%-34s %7s %10s %12s %12s %12s %8s %8s\n' packing bonds controller "YADE /s" "yade-cpm /s" "own law /s" "×YADE" "×YADE"
for packing in "$@"; do
    yade_json="$(PACKING="$packing" STEPS="$steps" yade -n -j1 -x benches/yade_speed.py 2>/dev/null | grep '^{')"
    cpm_json="$(RAYON_NUM_THREADS=1 "$pericell" bench --packing "$packing" --law yade-cpm --steps "$steps" --json)"
    own_json="$(RAYON_NUM_THREADS=1 "$pericell" bench --packing "$packing" --steps "$steps" --json)"
    python3 - "$packing" "$yade_json" "$cpm_json" "$own_json" <<'EOF'
import json, sys
packing, yade, cpm, own = sys.argv[1], sys.argv[2], json.loads(sys.argv[3]), json.loads(sys.argv[4])
yade = [json.loads(l) for l in yade.splitlines()]
for y in yade:
    c = next(x for x in cpm["cases"] if x["controller"] == y["controller"])
    o = next(x for x in own["cases"] if x["controller"] == y["controller"])
    ry, rc, ro = y["bond_updates_per_second"], c["bond_updates_per_second"], o["bond_updates_per_second"]
    print(f"{packing:<34} {c['bonds']:>7} {str(y['controller']):>10} {ry:>12.3e} {rc:>12.3e} {ro:>12.3e} "
          f"{rc / ry:>8.1f} {ro / ry:>8.1f}")
    if y["bonds"] != c["bonds"]:
        print(f"  note: YADE bonded {y['bonds']} pairs, pericell {c['bonds']}", file=sys.stderr)
EOF
done
echo "(bond updates per second on one thread; ×YADE: pericell's yade-cpm, then its own damage-plastic law, over YADE)"
