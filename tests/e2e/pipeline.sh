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
# === classify ==================================================================================
# === imitate ===================================================================================

echo "pipeline.sh: ok"
