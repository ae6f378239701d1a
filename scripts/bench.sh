#!/usr/bin/env bash
# `make bench`: every benchmark, each printing its figures and ratios against a baseline run in the same
# invocation. The classify benchmark needs a kitchen exploration and test set: made here under
# runs/bench/ (resumed when they exist). The imitation study runs at one exploration and one
# demonstration seed here; its full size is `benchmarks/bench_imitate.py` with its defaults (~35 min).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=.venv/bin/python
CAVER=.venv/bin/caver
work=runs/bench
mkdir -p "$work"
for b in store audio acoustics sim memory motion weights evaluate explore; do
  echo "== benchmarks/bench_$b.py"
  $PY "benchmarks/bench_$b.py"
done
echo "== benchmarks/bench_classify.py"
$CAVER explore --scene kitchen --seed 0 --store "$work/kitchen-curious-s0.h5" > /dev/null
[ -f "$work/kitchen-testset.h5" ] || $CAVER testset make --scene kitchen -o "$work/kitchen-testset.h5" > /dev/null
$PY benchmarks/bench_classify.py "$work/kitchen-curious-s0.h5" "$work/kitchen-testset.h5"
echo "== benchmarks/bench_imitate.py (one exploration and one demonstration seed)"
$PY benchmarks/bench_imitate.py --exploration-seeds 1 --demo-seeds 1 --work "$work/imitate"
