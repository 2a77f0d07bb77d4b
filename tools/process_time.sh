#!/usr/bin/env bash
# CPU time of a small model's whole run as a process (start, load, compile, run, exit):
# `perf stat -e task-clock` over RUNS processes of each command, in ROUNDS rounds that
# alternate with `/bin/true` (the machine's floor for starting any process) and
# `blocksim --version` (blocksim's own start), so that a shared machine's drift shows in
# the floor of the same round. Prints one line per round and the medians.
#
#   tools/process_time.sh [BLOCKSIM] [ROUNDS] [RUNS]
#   tools/process_time.sh target/x86_64-unknown-linux-gnu/release/blocksim 6 100
#
# BLOCKSIM defaults to the static release build (`cargo build-static`), else to
# `cargo build --release`'s. perf is Debian's `linux-perf` package.
set -euo pipefail
cd "$(dirname "$0")/.."
default=target/x86_64-unknown-linux-gnu/release/blocksim
[ -x "$default" ] || default=target/release/blocksim
BIN=${1:-$default}
ROUNDS=${2:-6}
RUNS=${3:-100}
MODEL=models/control/shift_hysteresis.toml
[ -x "$BIN" ] || { echo "no blocksim at $BIN (cargo build-static, or cargo build --release)" >&2; exit 2; }
command -v perf >/dev/null || { echo "perf is not installed (Debian: apt-get install linux-perf)" >&2; exit 2; }
"$BIN" run "$MODEL" --quiet || { echo "$BIN cannot run $MODEL" >&2; exit 2; }

# Milliseconds of task-clock per process, the mean over RUNS processes of the command.
task_clock_ms() {
    perf stat -r "$RUNS" -x, -e task-clock "$@" 2>&1 >/dev/null | awk -F, '$3 == "task-clock" {print $1; exit}'
}

floor=() version=() run=()
printf '%-6s %12s %18s %14s\n' round "/bin/true ms" "blocksim -V ms" "run ms"
for round in $(seq "$ROUNDS"); do
    floor+=("$(task_clock_ms /bin/true)")
    version+=("$(task_clock_ms "$BIN" --version)")
    run+=("$(task_clock_ms "$BIN" run "$MODEL" --quiet)")
    printf '%-6s %12.3f %18.3f %14.3f\n' "$round" "${floor[-1]}" "${version[-1]}" "${run[-1]}"
done
median() { printf '%s\n' "$@" | sort -g | awk '{v[NR]=$1} END {print (NR % 2) ? v[(NR+1)/2] : (v[NR/2] + v[NR/2+1]) / 2}'; }
printf '%-6s %12.3f %18.3f %14.3f\n' median "$(median "${floor[@]}")" "$(median "${version[@]}")" "$(median "${run[@]}")"
echo "($MODEL --quiet by $BIN)"
