#!/usr/bin/env bash
# The whole test suite: set-up (first run only), then every test of the workspace, including the
# DDS interop tests against Cyclone DDS and the cross-process tests.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
launch_scripts/setup.sh
# Two cores: build with both, run test binaries one test at a time where they use DDS (see tests/).
cargo test --workspace --no-fail-fast "$@"
