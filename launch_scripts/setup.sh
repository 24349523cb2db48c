#!/usr/bin/env bash
# One-time (and idempotent) set-up of a checkout: a project-local Python environment with libtorch
# and the test peers, and .cargo/config.toml so that plain `cargo build`, `cargo test` and
# `cargo run` find libtorch and the binaries run without anything exported.
# Needs only Rust (cargo) and Python 3.11 with venv and pip. Re-running it is cheap.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$root/.venv"
req="$root/launch_scripts/requirements.txt"
say() { echo "[setup] $*" >&2; }

command -v cargo >/dev/null || { say "cargo not found: install Rust (https://rustup.rs) first"; exit 1; }
python="${ROBOPACK_PYTHON:-}"
if [ -z "$python" ]; then
  for p in python3.11 python3; do
    if command -v "$p" >/dev/null && "$p" -c 'import sys; sys.exit(0 if sys.version_info[:2] >= (3, 10) else 1)'; then
      python="$p"; break
    fi
  done
fi
[ -n "$python" ] || { say "Python 3.11 not found"; exit 1; }

if [ ! -x "$venv/bin/python" ]; then
  say "creating $venv"
  "$python" -m venv "$venv"
fi

stamp="$venv/.robopack-requirements"
want="$(sha256sum "$req" | cut -d' ' -f1)"
if [ "$(cat "$stamp" 2>/dev/null || true)" != "$want" ]; then
  say "installing Python packages (torch==2.15.0 is large; this takes a few minutes once)"
  # torch and its CUDA libraries take about 5.5 GB installed; pip's cache would hold a second
  # copy of the wheels, hence --no-cache-dir.
  free_kb="$(df -Pk "$root" | awk 'NR == 2 { print $4 }')"
  if [ -n "$free_kb" ] && [ "$free_kb" -lt $((8 * 1024 * 1024)) ]; then
    say "warning: $((free_kb / 1024)) MiB free under $root; the Python packages need about 5.5 GB and a clean build about 5 GB more"
  fi
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check --no-cache-dir -r "$req"
  echo "$want" > "$stamp"
fi

torch_dir="$("$venv/bin/python" -c 'import torch, os; print(os.path.dirname(torch.__file__))')"
[ -f "$torch_dir/lib/libtorch_cpu.so" ] || { say "libtorch not found under $torch_dir/lib"; exit 1; }

mkdir -p "$root/.cargo"
config="$root/.cargo/config.toml"
new_config="$(cat <<TOML
# Written by launch_scripts/setup.sh for this checkout; re-run the script instead of editing.
[env]
# tch's build script links against the libtorch of the project's Python environment.
LIBTORCH = "$torch_dir"
# Tests find the Python peers (cyclonedds, rosbags, mcap) here.
ROBOPACK_PYTHON = "$venv/bin/python"

[build]
# Binaries find libtorch at run time without LD_LIBRARY_PATH.
rustflags = ["-C", "link-args=-Wl,-rpath,$torch_dir/lib"]
TOML
)"
if [ "$(cat "$config" 2>/dev/null || true)" != "$new_config" ]; then
  say "writing $config"
  printf '%s\n' "$new_config" > "$config"
fi
