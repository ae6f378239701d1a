#!/usr/bin/env bash
# `make demo`: the most complete pipeline that exists, on the simulator.
set -euo pipefail
cd "$(dirname "$0")/.."
CAVER=.venv/bin/caver
out=runs/demo
mkdir -p "$out"
echo "make demo: the exploration pipeline is not built yet; showing the store tools."
$CAVER --help
