#!/usr/bin/env python3
"""Wall time of two blocksim binaries on the same command, in alternating pairs.

A shared machine's speed drifts by a factor of two within hours, so a before/after
comparison is only worth its ratio measured in one run: each pair runs both binaries
back to back (which goes first alternates), and the ratio reported is the median of the
pairs' ratios. Prints each binary's median and fastest wall time and that ratio (NEW/OLD).

    tools/compare_speed.py OLD NEW PAIRS blocksim-arguments...
    tools/compare_speed.py /tmp/blocksim_before target/release/blocksim 6 \\
        run models/amt4_us06.toml --quiet
"""

import statistics
import subprocess
import sys
import time


def wall_s(binary, args):
    start = time.perf_counter()
    subprocess.run([binary, *args], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
    return time.perf_counter() - start


def main():
    if len(sys.argv) < 5:
        sys.exit(__doc__)
    old, new, pairs, args = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4:]
    times = {old: [], new: []}
    ratios = []
    for k in range(pairs):
        order = (old, new) if k % 2 == 0 else (new, old)
        for binary in order:
            times[binary].append(wall_s(binary, args))
        ratios.append(times[new][-1] / times[old][-1])
    for name, binary in (("old", old), ("new", new)):
        t = times[binary]
        print(f"{name}: median {statistics.median(t):.3f} s, fastest {min(t):.3f} s  ({binary})")
    print(f"new/old: {statistics.median(ratios):.3f} (median of {pairs} pairs)")


if __name__ == "__main__":
    main()
