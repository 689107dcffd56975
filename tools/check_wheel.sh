#!/usr/bin/env bash
# Build the wheel, install it into a fresh venv outside the checkout, and check that what
# `pip install .` delivers works on its own: every module of packtherm imports, the CLI
# answers, and real commands run on the bundled data from a neutral directory.
# Usage: tools/check_wheel.sh [PYTHON]   (CI runs it; takes ~1-2 min, mostly pip)
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
python=${1:-python3}
work=$(mktemp -d /tmp/packtherm-wheel.XXXXXX)
trap 'rm -rf "$work"' EXIT

echo "== build the wheel"
"$python" -m pip wheel --quiet --no-deps --wheel-dir "$work/dist" "$repo"
wheel=$(ls "$work"/dist/packtherm-*.whl)
echo "$wheel"

echo "== fresh venv, install the wheel (no extras, at the locked versions)"
"$python" -m venv "$work/venv"
"$work/venv/bin/pip" install --quiet -c "$repo/constraints.txt" "$wheel"

cd "$work"  # neutral directory: nothing of the checkout on sys.path
echo "== import every module"
"$work/venv/bin/python" - "$repo" <<'PY'
import importlib, pkgutil, sys
from pathlib import Path
import packtherm.models, packtherm.drivers, packtherm.service, packtherm.deploy
repo = Path(sys.argv[1])
# modules of an optional extra: without it they must fail on exactly that import
OPTIONAL = {"packtherm.models.forecast.train_lm": "torch",
            "packtherm.models.forecast.torch_narx": "torch",
            "packtherm.service.dashboard.server": "aiohttp"}
names = []
for pkg in (packtherm.models, packtherm.drivers, packtherm.service):
    for info in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."):
        names.append(info.name)
for name in names:
    try:
        module = importlib.import_module(name)
    except ModuleNotFoundError as exc:
        assert OPTIONAL.get(name) == exc.name, f"{name}: {exc}"
        continue
    assert str(repo) not in str(getattr(module, "__file__", "")), f"{name} imported from the checkout"
# every source module of the checkout is in the wheel
expected = set()
for folder, prefix in (("models", "packtherm.models"), ("drivers", "packtherm.drivers"),
                       ("service", "packtherm.service")):
    for path in (repo / folder).rglob("*.py"):
        rel = path.relative_to(repo / folder).with_suffix("")
        parts = [p for p in rel.parts if p != "__init__"]
        expected.add(".".join([prefix, *parts]))
missing = sorted(expected - set(names) - {"packtherm.models", "packtherm.drivers", "packtherm.service"})
assert not missing, f"modules of the checkout missing from the wheel: {missing}"
print(f"imported {len(names)} modules")
PY

echo "== the installed command on bundled data"
"$work/venv/bin/packtherm" --version
"$work/venv/bin/packtherm" cell > /dev/null
log=$("$work/venv/bin/python" -c "from packtherm.deploy import bundled; print(bundled('logs/bus-route-aggressive-25c.log.gz'))")
config=$("$work/venv/bin/python" -c "from packtherm.deploy import bundled; print(bundled('config/default.yaml'))")
"$work/venv/bin/packtherm" decode "$log" --config "$config" --out "$work/samples.csv" > "$work/decode.txt"
head -1 "$work/decode.txt"
"$work/venv/bin/packtherm" validate "$work/samples.csv" --pack 160S20P --out "$work/validate" | tail -1
echo "wheel check passed"
