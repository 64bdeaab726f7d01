#!/usr/bin/env bash
# Remake simscenes-bench-v1 from its procedural sources (run from the repository root).
# The frozen files are the benchmark: remaking them is a new version (simscenes-bench-v2),
# never an edit of v1.
set -euo pipefail
here=assets/simscenes-bench-v1
for src in "$here"/sources/*.yaml; do
  name=$(basename "$src" .yaml)
  rm -rf "$here/$name"
  simscenes export-scene "$src" --out "$here/$name/scene.glb" --trajectories "$here/$name/trajectories" \
    --config-out "configs/bench/$name.yaml"
done
