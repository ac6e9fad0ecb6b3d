#!/usr/bin/env bash
# Fuzz crate in CI (issue 16): always builds every target (`cargo build` of fuzz/); with a
# nightly toolchain and cargo-fuzz, runs each target for a bounded time (FUZZ_SECONDS, default
# 60) on a corpus seeded from the regression inputs; without them the runs are skipped with a
# message. Found inputs live in fuzz/regressions/<target>/ and are replayed by the build's
# binaries on every run (uninstrumented binaries run the given files once and exit).
set -euo pipefail
cd "$(dirname "$0")/../fuzz"
export CARGO_TERM_COLOR=never
cargo build -q
targets=$(sed -n 's/^name = "\(.*\)"$/\1/p' Cargo.toml | grep -v '^dynray-fuzz$')
for t in $targets; do
  [ -x "target/debug/$t" ] || { echo "fuzz: target $t did not build" >&2; exit 1; }
done
echo "fuzz: built $(echo $targets | wc -w) targets: $(echo $targets)"
for t in $targets; do
  dir="regressions/$t"
  if [ -d "$dir" ] && [ -n "$(ls -A "$dir" 2>/dev/null)" ]; then
    "target/debug/$t" "$dir"/* >/dev/null 2>&1 \
      || { echo "fuzz: a regression input of $t fails again" >&2; exit 1; }
    echo "fuzz: $t replays $(ls "$dir" | wc -l) regression input(s)"
  fi
done
if ! rustup toolchain list 2>/dev/null | grep -q nightly || ! cargo fuzz --help >/dev/null 2>&1; then
  echo "fuzz: no nightly toolchain with cargo-fuzz here: bounded fuzz runs skipped"
  exit 0
fi
secs=${FUZZ_SECONDS:-60}
for t in $targets; do
  corpus=$(mktemp -d)
  [ -d "regressions/$t" ] && cp -r "regressions/$t"/. "$corpus"/ 2>/dev/null || true
  cargo +nightly fuzz run -O "$t" "$corpus" -- -max_total_time="$secs" 2>&1 | tail -n 3
  rm -rf "$corpus"
done
