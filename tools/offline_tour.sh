#!/usr/bin/env bash
# The offline commands on the bundled data, one after the other (`make tour`; the onboard
# service's demo is `packtherm demo`, what `make demo` runs):
#   bundled candump log -> CAN decoding by the default signal map -> 1 Hz samples
#   -> TECM run on the decoded current, compared with the logged voltage/temperature: a
#      self-consistency check (the bundled log was simulated by this same TECM and cell),
#      not an accuracy figure; the accuracy against the physics reference is in
#      docs/results.md
#   -> a fresh simulated drive, and the driving-style PCA of the paper's table.
set -euo pipefail
deploy=$(cd "$(dirname "$0")/../deploy" && pwd)
out=${OUT:-out/tour}
mkdir -p "$out"
log="$deploy/logs/bus-route-aggressive-25c.log.gz"
config="$deploy/config/default.yaml"

echo "== cell parameters"
packtherm cell
echo "== decode the bundled CAN log ($log)"
packtherm decode "$log" --config "$config" --out "$out/samples.csv"
echo "== self-consistency check: the TECM on the decoded samples of a log this same TECM and cell"
echo "   simulated (so the errors show decoding and the DBC's rounding, not the model's accuracy;"
echo "   accuracy against the physics reference: docs/results.md)"
packtherm validate "$out/samples.csv" --pack 160S20P --out "$out/validate"
echo "== simulate a drive (driver C, bus route, 25 °C)"
packtherm simulate --cycle bus-route --driver C --ambient 25 --soc 0.9 --seed 1 --out "$out/simulate"
echo "== driving-style PCA of the paper's Tables 4-7"
packtherm styles --table "$deploy/examples/paper-driver-table.csv" --out "$out/styles"
echo "== done: outputs under $out"
