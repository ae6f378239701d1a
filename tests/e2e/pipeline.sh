#!/usr/bin/env bash
# The subcommands chained through their stores on small budgets, exactly as a user's script would:
# every stage reads what the previous one wrote, and every report is read back as JSON.
# Run by `make test`. Each command family adds its block below.
set -euo pipefail
cd "$(dirname "$0")/../.."
CAVER=${CAVER:-.venv/bin/caver}
PY=${PY:-.venv/bin/python}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
step() { echo "== pipeline: $*" >&2; }
json() { "$PY" -c "import json,sys; d=json.load(open(sys.argv[1])); print(eval(sys.argv[2], {}, {'d': d}))" "$@"; }

$CAVER --version
$CAVER --help >/dev/null
$CAVER scene list --json > "$work/scenes.json"
test "$(json "$work/scenes.json" "len(d['environments'])")" -ge 5
$CAVER scene show --scene kitchen --index 1 -o "$work/kitchen-1.png" --json > "$work/scene.json"
test "$(json "$work/scene.json" "len(d['visible_pixels']) > 0")" = True && test -s "$work/kitchen-1.png"

# --- calibrate: camera extrinsics and the strike threshold --------------------------------------
step calibrate
$CAVER calibrate -o "$work/calibration.yaml" --json > "$work/calibration.json"
test "$(json "$work/calibration.json" "d['camera']['true_error_mm'] < 5")" = True

# --- explore: curious and a baseline on the kitchen, two samples per scene ----------------------
step explore
for strategy in curious random; do
  $CAVER --set audio.calibration="$work/calibration.yaml" explore --scene kitchen --strategy "$strategy" \
    --budget 2 --seed 3 --store "$work/$strategy.h5" --json > "$work/explore-$strategy.json"
  test "$(json "$work/explore-$strategy.json" "d['complete']")" = True
  $CAVER store verify "$work/$strategy.h5" > /dev/null
done
$CAVER store info "$work/curious.h5" --json > "$work/info.json"
test "$(json "$work/info.json" "d['ok']")" -eq 10
# running it again resumes a finished run: nothing new is collected
$CAVER --set audio.calibration="$work/calibration.yaml" explore --scene kitchen --budget 2 --seed 3 \
  --store "$work/curious.h5" --json > "$work/explore-again.json"
test "$(json "$work/explore-again.json" "d['resumed_from']")" -ge 10
# the strike detector's levels are part of the run: an edited calibration file refuses the resume
cp "$work/calibration.yaml" "$work/calibration-as-run.yaml"
sed -i 's/threshold_db: .*/threshold_db: 40.0/' "$work/calibration.yaml"
rc=0; $CAVER --set audio.calibration="$work/calibration.yaml" explore --scene kitchen --budget 2 --seed 3 \
  --store "$work/curious.h5" 2> "$work/err.txt" || rc=$?
test "$rc" -eq 2 && grep -q "detection_levels: stored" "$work/err.txt"
mv "$work/calibration-as-run.yaml" "$work/calibration.yaml"

# --- testset + evaluate-mcd: audio prediction error as the memory grows ------------------------
step testset make
$CAVER testset make --scene kitchen --points-per-part 1 -o "$work/testset.h5" --json > "$work/testset.json"
test "$(json "$work/testset.json" "d['samples'] > 10")" = True
step evaluate-mcd
$CAVER evaluate-mcd "$work/curious.h5" "$work/random.h5" --testset "$work/testset.h5" --out "$work/eval" \
  --json > "$work/eval.json"
test "$(json "$work/eval.json" "len(d['runs'])")" -eq 2
test -s "$work/eval/mcd.png"

# === fit-weights ===============================================================================
# fit-weights on the fixture in ObjectFolder 2.0 layout (one view, 6 points per object: fast); the weights
# are read back by explore and recorded in its store; the in-domain mode fits on the curious run's samples
step datasets make-objectfolder-fixture
$CAVER datasets make-objectfolder-fixture "$work/objectfolder" --json > "$work/fixture.json"
test "$(json "$work/fixture.json" "len(d['objects'])")" -eq 14
step fit-weights
$CAVER --set fit_weights.views=1 --set fit_weights.points_per_view=6 fit-weights "$work/objectfolder" \
  --out "$work/weights.yaml" --save-samples "$work/objectfolder.h5" --json > "$work/fit.json"
test "$(json "$work/fit.json" "sorted(d['scores']['held_out']) == ['least_squares', 'nnls', 'uniform']")" = True
test "$(json "$work/fit.json" "d['counts']['objects']")" -eq 14
$CAVER fit-weights --store "$work/objectfolder.h5" --pairs 2000 --out "$work/refit.yaml" --json > "$work/refit.json"
test "$(json "$work/refit.json" "d['counts']['samples'] == 84 and d['source']['store'].endswith('.h5')")" = True
$CAVER --set fit_weights.split=samples fit-weights --store "$work/curious.h5" --pairs 500 \
  --out "$work/in-domain.yaml" --json > "$work/in-domain.json"
test "$(json "$work/in-domain.json" "d['counts']['samples']")" -eq 10
$CAVER --set audio.calibration="$work/calibration.yaml" explore --scene kitchen --budget 1 --seed 4 \
  --weights "$work/weights.yaml" --store "$work/weighted.h5" --json > "$work/explore-weighted.json"
$CAVER store info "$work/weighted.h5" --json > "$work/weighted-info.json"
test "$(json "$work/weighted-info.json" "sorted(d['weights']['values'].items())")" = \
  "$(json "$work/fit.json" "sorted(d['weights'].items())")"
test "$(json "$work/weighted-info.json" "d['weights']['provenance']['source']")" = fit-weights
rc=0; $CAVER fit-weights "$work/nowhere" 2> "$work/err.txt" || rc=$?
test "$rc" -eq 2 && grep -q "data set folder not found" "$work/err.txt"
# === end fit-weights ===========================================================================
# === classify ==================================================================================
# a 2-run learning curve of the curious run, a model trained on it, the material of a new strike
step classify curve
$CAVER classify curve "$work/curious.h5" --testset "$work/testset.h5" --runs 2 --steps 5,10 \
  --out "$work/classify" --json > "$work/classify.json"
test "$(json "$work/classify.json" "d['curves'][0]['steps']")" = "[5, 10]"
test "$(json "$work/classify.json" "0 <= d['final']['kitchen']['audiovisual'] <= 1")" = True
test -s "$work/classify/classify.png" && test -s "$work/classify/confusion.png"
step classify train+predict
$CAVER classify train "$work/curious.h5" -o "$work/materials.pt" --json > "$work/classify-train.json"
# a human annotator's sheet (every strike, the captures marked), read back as the labels
$CAVER classify label-sheet "$work/curious.h5" -o "$work/labels.csv" --images "$work/labels" --json \
  > "$work/sheet.json"
test "$(json "$work/sheet.json" "d['strikes'] == d['labelled'] and len(d['images']) == d['captures']")" = True
$CAVER classify train "$work/curious.h5" --labels "$work/labels.csv" -o "$work/relabelled.pt" --json \
  > "$work/relabelled.json"
test "$(json "$work/relabelled.json" "d['samples']")" -eq "$(json "$work/sheet.json" "d['strikes']")"
test "$(json "$work/classify-train.json" "d['samples']")" -eq 10
# the new strike: the first test strike's clip in a quiet half-second recording, struck at its point
hit=$("$PY" - "$work/testset.h5" "$work/hit.wav" <<'PYEOF'
import sys
import numpy as np
import soundfile as sf
from caver_cli.store import SampleStore
with SampleStore.open(sys.argv[1]) as store:
    test = store.testset(store.testset_names()[0])
clip = test.columns["audio/clip"][0]
y = np.random.default_rng(0).normal(scale=1e-4, size=22050)
y[4410:4410 + len(clip)] += clip
sf.write(sys.argv[2], y.astype(np.float32), 44100)
print(*test.columns["point"][0], test.columns["scene"][0], test.columns["object"][0])
PYEOF
)
read -r x y z hit_scene hit_object <<< "$hit"
# the look of the test strike's point in the exploration's capture of its scene: the object it struck
$CAVER classify predict "$work/materials.pt" --audio "$work/hit.wav" --store "$work/curious.h5" --point "$x" "$y" "$z" \
  --scene "$hit_scene" --json > "$work/predict.json"
test "$(json "$work/predict.json" "d['model'] == 'audiovisual' and d['material'] in d['probabilities'] \
  and d['look']['object'] == '$hit_object' and 0 < d['look']['vision_weight'] <= 1")" = True
rc=0; $CAVER classify predict "$work/missing.pt" --audio "$work/hit.wav" 2> "$work/err.txt" || rc=$?
test "$rc" -eq 2 && grep -q "no model file" "$work/err.txt"
# === end classify ==============================================================================
# === imitate ===================================================================================
# a person's song rendered in simulation, heard by ear from a small exploration, played back by the robot
step demo-audio
$CAVER demo-audio song --instrument xylophone --notes "C E G C6" --seed 100 -o "$work/song.wav" --json > "$work/demo.json"
test "$(json "$work/demo.json" "d['events']")" -eq 4 && test -s "$work/song.csv"
$CAVER audio inspect "$work/song.wav" -o "$work/song.png" --json > "$work/inspect.json"
test "$(json "$work/inspect.json" "len(d['strikes'])")" -eq 4 && test -s "$work/song.png"
$CAVER explore --scene instruments --budget 12 --seed 0 --store "$work/instruments.h5" --json > /dev/null
step imitate song
$CAVER imitate "$work/song.wav" --scene instruments --instrument xylophone --store "$work/instruments.h5" \
  --truth "$work/song.csv" --play --json > "$work/imitate.json"
test "$(json "$work/imitate.json" "d['score']['detected']")" -eq 4
test "$(json "$work/imitate.json" "d['performance']['heard_back'] == [s['label'] for s in d['strikes']]")" = True
test -s "$work/song.performance.wav" && test -s "$work/song.imitate.csv"
step imitate placement
$CAVER demo-audio placement --object ceramic-cup --on plate --seed 100 -o "$work/place.wav" --json > /dev/null
$CAVER explore --scene pickplace --budget 18 --seed 0 --store "$work/pickplace.h5" --json > /dev/null
$CAVER imitate placement "$work/place.wav" --scene pickplace --on plate --store "$work/pickplace.h5" \
  --truth "$work/place.csv" --json > "$work/placement.json"
test "$(json "$work/placement.json" "len(d['ranking'])")" -eq 6
# bad input is one line and exit status 2
rc=0; $CAVER imitate "$work/song.wav" --instrument xylophone --store "$work/missing.h5" 2> "$work/err.txt" || rc=$?
test "$rc" -eq 2 && grep -q "no store at" "$work/err.txt"
# === end imitate ===============================================================================

echo "pipeline.sh: ok"
