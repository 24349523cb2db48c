#!/usr/bin/env bash
# The project's main job: set-up (first run only), a release build of every binary, then the
# demo graph of launch_scripts/sim_demo.launch.yaml. Extra arguments go to `robopack launch`.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
launch_scripts/setup.sh
cargo build --release --workspace --bins
out="${ROBOPACK_DEMO_OUT:-out/sim_demo_bag}"
if [ -e "$out" ]; then
  echo "[demo] replacing the previous demo recording $out" >&2
  rm -rf "$out"
fi
export ROBOPACK_DEMO_OUT="$out"
target/release/robopack launch "${LAUNCH_FILE:-launch_scripts/sim_demo.launch.yaml}" "$@"
target/release/robopack bag info "$out"
