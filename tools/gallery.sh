#!/usr/bin/env bash
# Run the shipped seed models and plot each into docs/NAME.png (the README gallery).
#
#   tools/gallery.sh                    every model below
#   tools/gallery.sh truck14 dct_hydraulic
#   BLOCKSIM=target/release/blocksim tools/gallery.sh
#
# BLOCKSIM is the blocksim command (default: a release build through cargo); the CSVs go
# to $CSV_DIR (default out/gallery), the plots to $DOCS (default docs). The plots are made
# by tools/plot_model.py (python3 with matplotlib).
set -euo pipefail
cd "$(dirname "$0")/.."

read -r -a blocksim <<< "${BLOCKSIM:-cargo run -q --release --no-default-features --bin blocksim --}"
python=${PYTHON:-python3}
csv_dir=${CSV_DIR:-out/gallery}
docs=${DOCS:-docs}

# name, model file, and the arguments of a second run plotted with the first ("" for none).
models=(
    "amt4               models/amt4.toml"
    "amt4_us06          models/amt4_us06.toml"
    "truck14            models/truck14.toml"
    "truck14_dyno       models/truck14_dyno.toml"
    "dct_self_energizing models/dct_self_energizing.toml --set energizing=0"
    "dct_hydraulic      models/dct_hydraulic.toml"
    "clutch_lockup      models/validation/clutch_lockup.toml"
    "coupled_clutches   models/validation/coupled_clutches.toml"
    "at6                models/at6.toml"
)

known=()
for entry in "${models[@]}"; do
    read -r name _ <<< "$entry"
    known+=("$name")
done
for w in "$@"; do
    if [[ ! " ${known[*]} " == *" $w "* ]]; then
        echo "gallery.sh: no model \`$w\`; known: ${known[*]}" >&2
        exit 2
    fi
done

mkdir -p "$csv_dir" "$docs"
for entry in "${models[@]}"; do
    read -r name model second <<< "$entry"
    if [ $# -gt 0 ] && [[ ! " $* " == *" $name "* ]]; then
        continue
    fi
    echo "== $name: ${blocksim[*]} run $model"
    csvs=("$csv_dir/$name.csv")
    "${blocksim[@]}" run "$model" --quiet --csv "${csvs[0]}"
    if [ -n "${second:-}" ]; then
        read -r -a extra <<< "$second"
        csvs+=("$csv_dir/${name}_2.csv")
        echo "== $name: ${blocksim[*]} run $model $second"
        "${blocksim[@]}" run "$model" "${extra[@]}" --quiet --csv "${csvs[1]}"
    fi
    "$python" tools/plot_model.py "$name" "${csvs[@]}" "$docs/$name.png"
done

