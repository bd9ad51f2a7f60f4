#!/bin/sh
# tools/ab_header.sh - the speed of this matdem.h against an older one, in
# one script: tools/ab_step.c is built against both (the same flags, the
# same driver), then run in interleaved rounds (the order flips each round)
# on the block and the bonded block, with 1 and 2 threads. Prints, per
# case, the best and the median element-steps per second of each and the
# ratios new / old (above 1: this header is faster). On a shared machine
# the same binary's runs can differ by 2x; the best of many short rounds is
# the figure that noise does not inflate, so it comes first.
#
#   tools/ab_header.sh [REV] [ROUNDS] [NX] [STEPS]    (make ab-header)
#   REV: a git revision of the baseline header (default e8f7207, the
#   header before the re-layering of 0.2); AB_RAW=file keeps every run
set -e
REV=${1:-e8f7207}; R=${2:-9}; NX=${3:-12}; ST=${4:-300}
T=${TMPDIR:-/tmp}/matdem_ab.$$
mkdir -p "$T/old"
trap 'rm -rf "$T"' EXIT
git show "$REV:matdem.h" > "$T/old/matdem.h"
F="-std=c99 -O3 -march=native -fno-math-errno -fno-trapping-math -fopenmp"
cc $F -I"$T/old" -Itools tools/ab_step.c -o "$T/ab_old" -lm
cc $F -I. -Itools tools/ab_step.c -o "$T/ab_new" -lm
: > "$T/out"
r=1
while [ $r -le $R ]; do
  for sc in block bonded; do for th in 1 2; do
    if [ $((r % 2)) = 1 ]; then order="old new"; else order="new old"; fi
    for h in $order; do
      echo "$sc $th $h $(OMP_NUM_THREADS=$th "$T/ab_$h" $sc $NX $ST)" >> "$T/out"
    done
  done; done
  r=$((r + 1))
done
[ -n "$AB_RAW" ] && cp "$T/out" "$AB_RAW" # every run, for a closer look
echo "matdem.h against $REV: $R interleaved rounds, block NX=$NX ($((4 * NX * NX * NX)) spheres), $ST steps"
python3 - "$T/out" <<'PY'
import collections, statistics, sys
d = collections.defaultdict(list)
for l in open(sys.argv[1]):
    sc, th, h, wall, cpu = l.split()
    d[(sc, th, h)].append(float(wall))
print("scene  threads  old best  new best  new/old best  new/old median")
for sc in ("block", "bonded"):
    for th in ("1", "2"):
        o, n = d[(sc, th, "old")], d[(sc, th, "new")]
        print(f"{sc:6s} {th:>7s}  {max(o):8.3e}  {max(n):8.3e}  {max(n) / max(o):12.3f}  "
              f"{statistics.median(n) / statistics.median(o):14.3f}")
PY
