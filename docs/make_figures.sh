#!/usr/bin/env bash
# Regenerates README's pictures from real runs: learns a gait per creature (mirrored legs,
# seed 0, the defaults otherwise) on two ranks and renders a filmstrip of each with
# evogen-analyze. About 2 minutes per creature on a 2-core machine.
set -euo pipefail
cd "$(dirname "$0")/.."
mkdir -p docs/img runs/readme
for creature in quadruped hexapod biped_ball; do
  run=runs/readme/$creature-mirrored.h5
  [ -f "$run" ] || mpirun -n 2 evogen-dist creature="$creature" sharing=mirrored seed=0 \
    run.path="$run"
  evogen-analyze video "$run" --filmstrip "docs/img/$creature.png" --frames 6 --seconds 4 \
    --width 480 --height 270 --quality high --no-progress -o "runs/readme/$creature.mp4"
done
evogen-analyze figures runs/readme/quadruped-mirrored.h5 -o docs/img/quadruped-figures \
  --format png
