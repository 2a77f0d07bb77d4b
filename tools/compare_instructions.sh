#!/usr/bin/env bash
# Instructions two blocksim binaries execute for the same command, under valgrind's
# callgrind: a count that repeats for the same binary and inputs whatever else the machine
# is doing, so a change of 1-3 % shows where wall times (tools/compare_speed.py) drown it in
# noise. Instructions are not time (cache misses, branch mispredictions, vectorised loops
# weigh differently): confirm a change that matters with compare_speed.py or a bench.
#
#   tools/compare_instructions.sh OLD NEW blocksim-arguments...
#   tools/compare_instructions.sh /tmp/blocksim_before target/release/blocksim \
#       run models/amt4_us06.toml --stop-time 30s --quiet
#
# Under callgrind a run takes some 50 times as long: cut long models with --stop-time.
# The profiles stay in $TMPDIR (callgrind.OLD.out, callgrind.NEW.out) for
# `callgrind_annotate --inclusive=yes FILE`.
set -euo pipefail
if [ $# -lt 3 ]; then
    sed -n '2,15p' "$0"
    exit 2
fi
command -v valgrind >/dev/null || { echo "valgrind is not installed (Debian: apt-get install valgrind)" >&2; exit 2; }
old=$1 new=$2
shift 2
out=${TMPDIR:-/tmp}
# Instruction count of one binary's run; its profile is kept as callgrind.NAME.out.
count_of() {
    local binary=$1 name=$2
    shift 2
    valgrind --tool=callgrind --callgrind-out-file="$out/callgrind.$name.out" "$binary" "$@" 2>&1 >/dev/null \
        | sed -n 's/.*refs: *//p' | tr -d ,
}
old_ir=$(count_of "$old" OLD "$@")
new_ir=$(count_of "$new" NEW "$@")
echo "old: $old_ir instructions  ($old)"
echo "new: $new_ir instructions  ($new)"
python3 -c "print(f'new/old: {$new_ir / $old_ir:.4f}')"
