"""bench/pose_fidelity.py writes the docs/results.md section it generates, and only that section, and its
JSON is what it wrote before its results became dataclasses (tests/bench/data/pose_bench_reference.json,
re-recorded with ``TELEARM_RECORD_RESULT_JSON=1``)."""

from __future__ import annotations

import importlib.util
import json
import os
import sys
from pathlib import Path

from result_json import mismatches, ordered

_PATH = Path(__file__).resolve().parents[2] / "bench" / "pose_fidelity.py"
_spec = importlib.util.spec_from_file_location("bench_pose_fidelity", _PATH)
assert _spec is not None and _spec.loader is not None
bench = importlib.util.module_from_spec(_spec)
sys.modules["bench_pose_fidelity"] = bench
_spec.loader.exec_module(bench)
REFERENCE = Path(__file__).parent / "data" / "pose_bench_reference.json"


def test_the_section_is_generated_and_replaced_in_place(tmp_path: Path) -> None:
    res = bench.run(dhp19=tmp_path / "absent")  # KERAAL CTK and its Vicon as perfect input only
    text = json.dumps(res.to_json(), indent=1, default=lambda o: o.tolist()).replace(str(bench.ROOT), "ROOT")
    if os.environ.get("TELEARM_RECORD_RESULT_JSON"):
        REFERENCE.write_text(text)
    diff = mismatches(ordered(text), ordered(REFERENCE.read_text()))
    assert not diff, f"{len(diff)} differences, first: {diff[:5]}"
    section = bench.markdown(res)
    assert section.startswith(bench.BEGIN) and section.endswith(bench.END) and bench.HEADING not in section
    assert "| robot, kinematic retargeter: pooled |" in section and "KERAAL CTK Vicon, filter none" in section
    doc = tmp_path / "results.md"
    doc.write_text("# Results\n\nbefore\n")
    bench.write_docs(doc, section)
    bench.write_docs(doc, section.replace("KERAAL CTK, Kinect v2", "KERAAL CTK (again), Kinect v2"))
    text = doc.read_text()
    assert text.startswith(f"# Results\n\nbefore\n\n{bench.HEADING}\n\n") and text.count(bench.BEGIN) == 1
    assert "(again)" in text
