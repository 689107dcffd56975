#!/usr/bin/env bash
# mypy over the package as it installs: models/, drivers/, service/ and deploy/ are
# packtherm.models, ... (setup.py maps the folders), which mypy cannot see through the
# editable install's import hook, so a tree of links under build/ gives it that layout.
# Usage: tools/typecheck.sh [PYTHON]   (CI runs it)
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
python=${1:-python3}
tree="$repo/build/typecheck"
rm -rf "$tree"
mkdir -p "$tree/packtherm"
for folder in models drivers service deploy; do
  ln -s "$repo/$folder" "$tree/packtherm/$folder"
done
: > "$tree/packtherm/__init__.py"
cd "$tree"
MYPYPATH="$tree" "$python" -m mypy --config-file "$repo/pyproject.toml" -p packtherm
