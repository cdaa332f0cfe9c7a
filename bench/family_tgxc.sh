#!/usr/bin/env bash
# tgxc alone on the fastCEMTSPFN-2 family, one instance at a time, with its
# defaults: prints per instance the exit code, the wall time and the summary
# line. The reference pipeline's side is bench/compare_phased.py --family.
#
#   cargo build --release -p tgxc
#   bench/family_tgxc.sh [target/release/tgxc] [instances...]
set -uo pipefail
cd "$(dirname "$0")/.."
bin=${1:-target/release/tgxc}
shift || true
files=("$@")
[ ${#files[@]} -eq 0 ] && files=(bench/data/fcemtspfn_family/*.json)
out=$(mktemp -d)
for f in "${files[@]}"; do
  b=$(basename "$f" .json)
  s=$(date +%s.%N)
  timeout 400 "$bin" solve examples/fast_cemtspfn_2.tgx --data "$f" --out "$out/$b" --log > "$out/$b.log" 2>&1
  rc=$?
  e=$(date +%s.%N)
  printf '%s rc=%s wall=%.2f %s\n' "$b" "$rc" "$(echo "$e - $s" | bc)" \
    "$(grep -E '^fast_cemtspfn_2:' "$out/$b.log" | cut -c1-150)"
done
echo "logs in $out"
