#!/usr/bin/env bash
# `make demo`: the main job on the simulator. Calibrate, explore the kitchen curiously and with the two
# baselines, then evaluate audio prediction on a held-out test set (the paper's Figure 4) and show
# what the store holds. Outputs go to runs/demo/ (re-running resumes and re-evaluates).
set -euo pipefail
cd "$(dirname "$0")/.."
CAVER=.venv/bin/caver
out=runs/demo
mkdir -p "$out"
calib="$out/calibration.yaml"

echo "== 1/4 calibrate: camera pose from the tool's bead, strike threshold from the room" >&2
[ -f "$calib" ] || $CAVER calibrate -o "$calib"

echo "== 2/4 test set: strikes on every part of every kitchen object, named by the oracle" >&2
[ -f "$out/kitchen-testset.h5" ] || $CAVER --set audio.calibration="$calib" testset make --scene kitchen \
  -o "$out/kitchen-testset.h5"

echo "== 3/4 explore the kitchen (5 scenes x 20 samples): curious, random, cycling" >&2
for strategy in curious random cycling; do
  $CAVER --set audio.calibration="$calib" explore --scene kitchen --strategy "$strategy" --seed 0 \
    --store "$out/kitchen-$strategy/store.h5"
done

echo "== 4/4 evaluate: MCD of vision -> audio prediction as the memory grows" >&2
$CAVER --set audio.calibration="$calib" evaluate-mcd "$out"/kitchen-*/store.h5 --testset "$out/kitchen-testset.h5" \
  --out "$out/evaluate-mcd"
$CAVER store info "$out/kitchen-curious/store.h5"

echo
echo "results in $out/:"
echo "  calibration.yaml                camera extrinsics and the strike threshold"
echo "  kitchen-<strategy>/store.h5     the runs' sample stores (caver store info / verify)"
echo "  evaluate-mcd/mcd.png, mcd.json  audio prediction error curves (the paper's Figure 4)"
