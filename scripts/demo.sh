#!/usr/bin/env bash
# The main job: installs the dependencies, builds, and runs the most complete end-to-end
# path that exists. Ctrl-C stops it.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh
./build/service/mocap bvh info data/clips/*.bvh
