"""docs/results.md is what tools/results_page.py makes of the committed bench JSON, every
figure on it comes from a JSON, and a missing JSON leaves one line. No packtherm import:
the script is loaded from this checkout's tools/."""

from __future__ import annotations

import importlib.util
import json
import shutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "bench" / "results"
TOOLS = ROOT / "tools"


def _load_script():
    sys.path.insert(0, str(TOOLS))  # the script imports its sections from tools/
    try:
        spec = importlib.util.spec_from_file_location("results_page", TOOLS / "results_page.py")
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module  # a dataclass looks its module up there
        spec.loader.exec_module(module)
        return module
    finally:
        sys.path.remove(str(TOOLS))


page = _load_script()


def _results(tmp_path: Path, *names: str) -> Path:
    """A results directory holding copies of the named JSON files only."""
    out = tmp_path / "results"
    out.mkdir()
    for name in names:
        shutil.copy(RESULTS / name, out / name)
    return out


def test_committed_page_is_the_scripts_output():
    assert (ROOT / "docs" / "results.md").read_text() == page.render_page(RESULTS)


def test_a_figure_comes_from_its_json(tmp_path):
    results = _results(tmp_path, "accuracy.json", "service.json")
    acc = json.loads((results / "accuracy.json").read_text())
    acc["drives"]["nedc-15c"]["voltage_max_abs_v"] = 0.0123456
    (results / "accuracy.json").write_text(json.dumps(acc))
    svc = json.loads((results / "service.json").read_text())
    svc["tick"]["tick_p99_ms"] = 1.987
    (results / "service.json").write_text(json.dumps(svc))

    text = page.render_page(results)
    assert "| nedc-15c | nedc, gentle driver | 160S20P, 0 | 0.51 | 0.64 | 12.35 |" in text
    assert "| tick, p99 | 1.99 ms | <= 2 ms | yes |" in text
    headline = page.render_headline(results)
    assert "max 12.35 mV" in headline and "0.55 / 1.99 ms" in headline


def test_a_missing_json_leaves_one_line(tmp_path):
    text = page.render_page(_results(tmp_path, "tecm.json"))
    note = "_Kalman estimator: left out, `bench/results/estimator.json` is missing._"
    assert note in text.splitlines()
    assert "## Kalman estimator" not in text
    assert "## TECM speed" in text
    assert "Kalman estimator" not in page.render_headline(tmp_path / "results")


def test_estimator_section_ignores_fields_it_does_not_know(tmp_path):
    results = _results(tmp_path, "estimator-tune.json")
    before = page.render_page(results)
    data = json.loads((results / "estimator-tune.json").read_text())
    data["schema"] = "a later format"
    for drive in data["drives"].values():
        drive["new_case"] = {"temperature_k": {}}
        drive["a"]["extra"] = [1, 2, 3]
    (results / "estimator-tune.json").write_text(json.dumps(data))
    assert page.render_page(results) == before


def test_headline_goes_between_the_markers_only():
    readme = f"intro\n{page.START}\nold table\n{page.END}\nrest\n"
    want = f"intro\n{page.START}\n\n| new |\n\n{page.END}\nrest\n"
    assert page.embed(readme, "| new |") == want
    assert page.embed("a README without markers\n", "| new |") is None


def test_check_names_the_stale_files(tmp_path):
    results = _results(tmp_path, "tecm.json")
    readme, out = tmp_path / "README.md", tmp_path / "results.md"
    readme.write_text(f"# x\n{page.START}\n{page.END}\n")
    files = page.expected(results, out, readme)
    assert page.stale(files) == [out, readme]
    for path, text in files.items():
        path.write_text(text)
    assert page.stale(page.expected(results, out, readme)) == []
    unmarked = tmp_path / "README-plain.md"
    unmarked.write_text("# no markers\n")
    assert unmarked not in page.expected(results, out, unmarked)


def test_a_json_of_another_format_stops_with_one_line(tmp_path):
    results = tmp_path / "results"
    results.mkdir()
    (results / "tecm.json").write_text(json.dumps({"profile": "1 h"}))
    with pytest.raises(SystemExit, match=r"^bench/results/tecm\.json: not what"):
        page.render_page(results)


def test_the_cooling_page_quotes_its_bench():
    """docs/cooling.md's tables are the bench's JSON as the results section renders it."""
    sys.path.insert(0, str(TOOLS))
    from results_sections.cooling import markdown

    doc = json.loads((RESULTS / "cooling.json").read_text())
    page_text = (ROOT / "docs" / "cooling.md").read_text()
    assert markdown(doc).strip() in page_text
