"""bench/results.py: the tables of docs/results.md are what the code gives now (the sections that take
seconds; ``headline`` runs the LKF grid, a minute, and is left to ``bench/results.py --check``), and a
section is rewritten in place, the prose around it kept."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

from doc_sections import markers, read_section, replace_section, scripts_in

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "results.md"
_spec = importlib.util.spec_from_file_location("bench_results", ROOT / "bench" / "results.py")
assert _spec is not None and _spec.loader is not None
bench = importlib.util.module_from_spec(_spec)
sys.modules["bench_results"] = bench
_spec.loader.exec_module(bench)


@pytest.mark.parametrize("name", ["noise", "scenarios", "keraal", "keraal-truth", "keraal-channels"])
def test_the_tables_from_the_project_data_are_what_the_code_gives(name: str) -> None:
    assert read_section(DOC.read_text(), bench.SCRIPT, name) == bench.SECTIONS[name].make(bench.SHARED)


@pytest.mark.parametrize("name", ["dhp19", "kinect-v1"])
def test_the_tables_from_the_shared_data_are_what_the_code_gives(name: str, shared_data: Path) -> None:
    assert read_section(DOC.read_text(), bench.SCRIPT, name) == bench.SECTIONS[name].make(shared_data)


def test_every_section_of_the_generator_and_of_the_other_benches_is_in_the_file() -> None:
    doc = DOC.read_text()
    assert all(read_section(doc, bench.SCRIPT, name) is not None for name in bench.SECTIONS)
    assert {"bench/results.py", "bench/pose_fidelity.py", "bench/net.py"} <= set(scripts_in(doc))


def test_check_names_a_stale_section_and_writes_nothing(tmp_path: Path, capsys) -> None:
    doc = tmp_path / "results.md"
    doc.write_text(DOC.read_text())
    assert bench.main(["--results", str(doc), "--only", "keraal", "--check"]) == 0
    stale = DOC.read_text().replace("| Kinect v2 | raw | -0.62 frames", "| Kinect v2 | raw | -0.63 frames")
    doc.write_text(stale)
    assert bench.main(["--results", str(doc), "--only", "keraal", "--check"]) == 1
    assert "section keraal differs" in capsys.readouterr().err
    assert doc.read_text() == stale
    assert bench.main(["--results", str(doc), "--only", "keraal"]) == 0
    assert doc.read_text() == DOC.read_text()


def test_a_section_is_replaced_in_place_or_appended_with_its_heading() -> None:
    begin, end = markers("bench/x.py", "a")
    assert (begin, end) == ("<!-- bench/x.py a: begin -->", "<!-- bench/x.py a: end -->")
    doc = f"# R\n\nbefore\n\n{begin}\nold\n{end}\n\nafter\n"
    replaced = replace_section(doc, "bench/x.py", "a", "new", "## A")
    assert replaced == f"# R\n\nbefore\n\n{begin}\nnew\n{end}\n\nafter\n"
    grown = replace_section(doc, "bench/y.py", None, "y's", "## Y")
    assert grown == doc + "\n## Y\n\n<!-- bench/y.py: begin -->\ny's\n<!-- bench/y.py: end -->\n"
    assert read_section(grown, "bench/y.py") == "y's" and read_section(grown, "bench/x.py") is None
    assert scripts_in(grown) == ["bench/x.py", "bench/y.py"]
