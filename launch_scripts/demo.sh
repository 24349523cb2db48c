#!/usr/bin/env bash
# The project's main job: set-up (first run only), a release build of every binary, then the
# demo graph of launch_scripts/sim_demo.launch.yaml. Extra arguments go to `robopack launch`.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
launch_scripts/setup.sh
cargo build --release --workspace --bins
exec target/release/robopack launch "${LAUNCH_FILE:-launch_scripts/sim_demo.launch.yaml}" "$@"
