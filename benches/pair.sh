#!/bin/bash
# Paired timing of two builds of benches/profile.rs, the stable A/B measure on this noisy VM:
# both run at once, one per core (cores swapped every run), so a change of the machine's
# speed hits both alike. Prints each run's user seconds; compare the means.
#
#   cargo build --release --example profile && cp target/release/examples/profile /tmp/prof_B
#   (the other build copied to /tmp/prof_A the same way)
#   bash benches/pair.sh 10 mc 3000000 /tmp/prof_A /tmp/prof_B
#
# A sixth argument gives B a workload of its own (two workloads of one build):
#   bash benches/pair.sh 8 weighted 10000000 target/release/examples/profile target/release/examples/profile forward
set -euo pipefail
reps=$1 workload=$2 n=$3 a=$4 b=$5 workload_b=${6:-$2}
out=$(mktemp)
for i in $(seq "$reps"); do
  if (( i % 2 )); then ca=0 cb=1; else ca=1 cb=0; fi
  ( /usr/bin/time -f "A %U" taskset -c $ca env RAYON_NUM_THREADS=1 "$a" "$workload" "$n" >/dev/null ) 2>>"$out" &
  ( /usr/bin/time -f "B %U" taskset -c $cb env RAYON_NUM_THREADS=1 "$b" "$workload_b" "$n" >/dev/null ) 2>>"$out" &
  wait
done
awk '{s[$1] += $2; c[$1]++; print} END {printf "mean: A %.3f s, B %.3f s (%d runs each)\n", s["A"] / c["A"], s["B"] / c["B"], c["A"]}' "$out"
rm -f "$out"
