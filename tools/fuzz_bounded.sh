#!/usr/bin/env bash
# A bounded fuzz campaign of the model loader and the expression parser (fuzz/README.md):
# each target runs for SECONDS_PER_TARGET (default 30) from the committed corpus, plus
# every saved regression input. CI ran this until it cost 4 of its 20 minutes; run it
# before a change to the loader or the expression language lands.
#
#     tools/fuzz_bounded.sh            # 30 s per target
#     SECONDS_PER_TARGET=300 tools/fuzz_bounded.sh
#
# cargo fuzz passes nightly-only compiler flags; RUSTC_BOOTSTRAP=1 lets the stable
# toolchain accept them. No sanitizer: the workspace forbids unsafe code, and the time
# is better spent on executions. `--dev` builds without optimisation: an optimised build
# of the targets takes minutes, for executions a short run does not need (the long
# campaigns of fuzz/README.md use the optimised build).
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${SECONDS_PER_TARGET:-30}"
if ! command -v cargo-fuzz >/dev/null 2>&1; then
    cargo install cargo-fuzz --locked --version 0.13.2
fi
for target in load_model expr; do
    work="$(mktemp -d)"
    (cd fuzz && RUSTC_BOOTSTRAP=1 cargo fuzz run --dev -s none "$target" "$work" "corpus/$target" "regressions/$target" -- \
        -dict="dict/$target.dict" -max_total_time="$seconds" -max_len=8192 -timeout=10 -verbosity=0 -print_final_stats=1)
    rm -rf "$work"
done
