#!/usr/bin/env bash
# Fuzz `TableView::parse` for a bounded time: `core/fuzz/run.sh [seconds]` (default 30).
# Installs cargo-fuzz if missing. cargo-fuzz needs nightly-only rustc flags (-Zsanitizer);
# on a stable toolchain RUSTC_BOOTSTRAP=1 unlocks them (set here unless a nightly is in use).
set -euo pipefail
SECS="${1:-30}"
cd "$(dirname "$0")/.."   # core/
if ! cargo fuzz --version >/dev/null 2>&1; then
  cargo install cargo-fuzz --locked
fi
if ! rustc --version | grep -q nightly; then
  export RUSTC_BOOTSTRAP=1
fi
# cargo-fuzz builds with its own RUSTFLAGS; a CI-wide -Dwarnings must not leak into libfuzzer's C++ build.
unset RUSTFLAGS
# Seed the corpus with valid tables (small: the fuzzer mutates them faster).
CORPUS=fuzz/corpus/parse_table
cargo run --quiet --release -p toptrack-core --example table_seed -- "$CORPUS"
# The target directory shared with host-tools/fuzz/run.sh (libfuzzer-sys is built once).
cargo fuzz run --target-dir ../target/fuzz parse_table "$CORPUS" -- -max_total_time="$SECS" -max_len=16384 -timeout=10 \
  -rss_limit_mb=2048 -malloc_limit_mb=1024
