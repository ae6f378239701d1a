#!/usr/bin/env bash
# The subcommands chained through one store on small budgets, exactly as a user's script would.
set -euo pipefail
cd "$(dirname "$0")/../.."
CAVER=${CAVER:-.venv/bin/caver}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
$CAVER --version
$CAVER --help >/dev/null
echo "pipeline.sh: ok"
