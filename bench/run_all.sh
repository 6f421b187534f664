#!/usr/bin/env bash
# Run every benchmark in turn (a few minutes each), then rewrite the README's benchmark
# section from bench/results/*.json. Run from anywhere, with the venv's python on PATH
# (or PYTHON=/path/to/python).
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-python}
for name in sim_efficiency feedback_cost early_stop parallel vs_evalparallel; do
    echo "== bench/$name.py" >&2
    "$PYTHON" "bench/$name.py"
done
echo "== bench/time_to_gait.py --biped" >&2
"$PYTHON" bench/time_to_gait.py --biped  # the quickstart, and the paper's biped beside it
"$PYTHON" bench/report.py
