#!/usr/bin/env bash
# Fuzz the parsers of the host tools and the runner for a bounded time each:
# `host-tools/fuzz/run.sh [seconds per target]` (default 15; two targets run at a time).
# Targets: parse_urdf, parse_runner_config, parse_path_file, parse_anchor, parse_grasp_file (the
# table has its own, core/fuzz/run.sh).
# Each corpus is seeded with the shipped files of its kind. Memory is capped (-rss_limit_mb,
# -malloc_limit_mb): an input that makes a parser allocate without bound is a crash.
# Installs cargo-fuzz if missing; on a stable toolchain RUSTC_BOOTSTRAP=1 unlocks the
# nightly-only flags it needs (-Zsanitizer).
set -euo pipefail
SECS="${1:-15}"
cd "$(dirname "$0")"   # host-tools/fuzz
REPO=../..
if ! cargo fuzz --version >/dev/null 2>&1; then
  cargo install cargo-fuzz --locked
fi
if ! rustc --version | grep -q nightly; then
  export RUSTC_BOOTSTRAP=1
fi
# cargo-fuzz builds with its own RUSTFLAGS; a CI-wide -Dwarnings must not leak into libfuzzer's C++ build.
unset RUSTFLAGS
seed() {   # seed <target> <files…>: copy the files that exist into the target's corpus
  local dir="corpus/$1"
  shift
  mkdir -p "$dir"
  local f
  for f in "$@"; do
    [ -f "$f" ] && cp "$f" "$dir/seed_$(basename "$f")"
  done
  return 0
}
seed parse_urdf "$REPO"/host-tools/models/*.urdf "$REPO"/rt-runner/tests/data/*.urdf
seed parse_path_file "$REPO"/host-tools/paths/*.toml "$REPO"/rt-runner/tests/data/*_path.toml
seed parse_runner_config "$REPO"/rt-runner/data/*.toml
seed parse_grasp_file "$REPO"/host-tools/grasps/*.toml
printf 'transport = "iceoryx2"\n[robot]\nname = "r"\nurdf = "r.urdf"\n[watchdog]\nq_min = [-1, -1]\nq_max = [1, 1]\n[stop]\nhold_ms = 100\n' \
  > corpus/parse_runner_config/seed_minimal.toml
seed parse_anchor $(ls "$REPO"/../shared/anchors/instances/*.json 2>/dev/null | grep -v toppra || true)
printf '%s' '{"schema": "toppra-anchor-instance/1", "name": "t", "family": "kin", "dof": 1, "N": 10, "sd_start": 0.0, "sd_end": 0.0, "ss_waypoints": [0.0, 1.0], "waypoints": [[0.0], [1.0]], "vlim": [[-1.0, 1.0]], "alim": [[-1.0, 1.0]], "spline": {"breakpoints": [0.0, 1.0], "coeffs": [[[0.0]], [[0.0]], [[1.0]], [[0.0]]], "bc_type": "not-a-knot"}}' \
  > corpus/parse_anchor/seed_tiny.json
# One target directory for both fuzz crates (core/fuzz/run.sh uses it too): libfuzzer-sys and
# the core are built once.
TARGET_DIR="$REPO/target/fuzz"
cargo fuzz build --target-dir "$TARGET_DIR"
mkdir -p logs
fuzz() {   # fuzz <target>: run it for SECS, its output in logs/<target>.log
  cargo fuzz run --target-dir "$TARGET_DIR" "$1" "corpus/$1" -- -max_total_time="$SECS" \
    -max_len=16384 -timeout=10 -rss_limit_mb=2048 -malloc_limit_mb=1024 -print_final_stats=1 \
    >"logs/$1.log" 2>&1
}
# Two targets at a time (one per core of the CI machine).
failed=()
for pair in "parse_urdf parse_runner_config" "parse_path_file parse_anchor" "parse_grasp_file"; do
  pids=()
  for target in $pair; do
    fuzz "$target" &
    pids+=("$!:$target")
  done
  for entry in "${pids[@]}"; do
    if wait "${entry%%:*}"; then
      echo "fuzz ${entry#*:}: $(grep -E '^Done' "logs/${entry#*:}.log" | tail -n 1)"
    else
      failed+=("${entry#*:}")
    fi
  done
done
for target in "${failed[@]}"; do
  tail -n 60 "logs/$target.log"
  echo "fuzz $target failed: the input is in host-tools/fuzz/artifacts/$target/"
done
[ ${#failed[@]} -eq 0 ]
