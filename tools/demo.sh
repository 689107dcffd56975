#!/usr/bin/env bash
# The main job on the built-in defaults (`make demo`). Until the 1 Hz service lands it runs
# the most complete chain that exists, on the bundled data only:
#   bundled candump log -> CAN decoding by the default signal map -> 1 Hz samples
#   -> TECM run on the decoded current, compared with the logged voltage/temperature
#   -> a fresh simulated drive, and the driving-style PCA of the paper's table.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
out=${OUT:-out/demo}
mkdir -p "$out"
log="$here/logs/bus-route-aggressive-25c.log.gz"
config="$here/config/default.yaml"

echo "== cell parameters"
packtherm cell
echo "== decode the bundled CAN log ($log)"
packtherm decode "$log" --config "$config" --out "$out/samples.csv"
echo "== TECM on the decoded samples (bundled cell parameters)"
packtherm validate "$out/samples.csv" --pack 160S20P --out "$out/validate"
echo "== simulate a drive (driver C, bus route, 25 C)"
packtherm simulate --cycle bus-route --driver C --ambient 25 --soc 0.9 --seed 1 --out "$out/simulate"
echo "== driving-style PCA of the paper's Tables 4-7"
packtherm styles --table "$here/examples/paper-driver-table.csv" --out "$out/drivers"
echo "== done: outputs under $out"
