#!/usr/bin/env bash
# `make demo`: the main job on the simulator. Calibrate, explore the kitchen curiously and with the two
# baselines, evaluate audio prediction on a held-out test set (the paper's Figure 4), show what the
# store holds, and classify materials (Figure 5). Outputs go to runs/demo/ (re-running resumes and re-evaluates).
set -euo pipefail
cd "$(dirname "$0")/.."
CAVER=.venv/bin/caver
out=runs/demo
mkdir -p "$out"
calib="$out/calibration.yaml"

echo "== 1/5 calibrate: camera pose from the tool's bead, strike threshold from the room" >&2
[ -f "$calib" ] || $CAVER calibrate -o "$calib"

echo "== 2/5 test set: strikes on every part of every kitchen object, named by the oracle" >&2
[ -f "$out/kitchen-testset.h5" ] || $CAVER --set audio.calibration="$calib" testset make --scene kitchen \
  -o "$out/kitchen-testset.h5"

echo "== 3/5 explore the kitchen (5 scenes x 20 samples): curious, random, cycling" >&2
for strategy in curious random cycling; do
  $CAVER --set audio.calibration="$calib" explore --scene kitchen --strategy "$strategy" --seed 0 \
    --store "$out/kitchen-$strategy/store.h5"
done

echo "== 4/5 evaluate: MCD of vision -> audio prediction as the memory grows" >&2
$CAVER --set audio.calibration="$calib" evaluate-mcd "$out"/kitchen-*/store.h5 --testset "$out/kitchen-testset.h5" \
  --out "$out/evaluate-mcd"
$CAVER store info "$out/kitchen-curious/store.h5"

echo "== 5/5 classify materials from vision, audio and both as the curious run's memory grows" >&2
$CAVER classify curve "$out/kitchen-curious/store.h5" --testset "$out/kitchen-testset.h5" --out "$out/classify"

echo
echo "results in $out/:"
echo "  calibration.yaml                camera extrinsics and the strike threshold"
echo "  kitchen-<strategy>/store.h5     the runs' sample stores (caver store info / verify)"
echo "  evaluate-mcd/mcd.png, mcd.json  audio prediction error curves (the paper's Figure 4)"
echo "  classify/                       material accuracy curves (Figure 5) and the confusion matrix"
