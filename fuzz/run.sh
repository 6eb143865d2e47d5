#!/usr/bin/env bash
# Runs one fuzz target for SECONDS (default 1800) with a corpus seeded from
# the repository's own files (fuzz/seeds/ holds small pictures for the image
# path), and prints libFuzzer's final statistics.
#   fuzz/run.sh TARGET [SECONDS]
# Targets: model_loader token_stream graph_json cem_json image_mask bank_loader.
# Needs cargo-fuzz (`cargo install cargo-fuzz`); RUSTC_BOOTSTRAP lets the
# stable toolchain build with the sanitizer flags cargo-fuzz passes. Built
# optimised with debug assertions (-a), so an integer overflow is a crash.
set -euo pipefail
cd "$(dirname "$0")"
target=$1
seconds=${2:-1800}
corpus=corpus/$target
mkdir -p "$corpus"
case $target in
  model_loader)
    (cd .. && cargo run --quiet --release -p procgen3d --example random_model -- cactus "fuzz/$corpus/tiny.pg3d" 16 1 \
      && cargo run --quiet --release -p procgen3d --example random_model -- cactus "fuzz/$corpus/tiny_rag.pg3d" 16 1 16) ;;
  bank_loader)
    (cd .. && cargo run --quiet --release -p procgen3d -- bank --category cactus --count 4 --side 16 --out "fuzz/$corpus/small.pgbk") ;;
  token_stream) for f in ../tests/golden/*.tokens; do cp "$f" "$corpus/"; done ;;
  graph_json) cp ../examples/graphs/*.json "$corpus/" ;;
  cem_json) cp ../tests/data/cem/*.json "$corpus/" ;;
  image_mask)
    cp seeds/image_mask/* "$corpus/"
    for f in ../examples/images/*.png; do
      if [ "$(stat -c %s "$f")" -le 65536 ]; then { printf '\0'; cat "$f"; } > "$corpus/$(basename "$f").bin"; fi
    done ;;
  *) echo "unknown target $target" >&2; exit 2 ;;
esac
RUSTC_BOOTSTRAP=1 cargo fuzz run -O -a "$target" "$corpus" -- \
  -max_total_time="$seconds" -max_len=65536 -rss_limit_mb=4096 -print_final_stats=1
