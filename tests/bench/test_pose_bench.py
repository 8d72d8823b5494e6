"""bench/pose_fidelity.py writes the docs/results.md section it generates, and only that section."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

_PATH = Path(__file__).resolve().parents[2] / "bench" / "pose_fidelity.py"
_spec = importlib.util.spec_from_file_location("bench_pose_fidelity", _PATH)
assert _spec is not None and _spec.loader is not None
bench = importlib.util.module_from_spec(_spec)
sys.modules["bench_pose_fidelity"] = bench
_spec.loader.exec_module(bench)


def test_the_section_is_generated_and_replaced_in_place(tmp_path: Path) -> None:
    res = bench.run(dhp19=tmp_path / "absent")  # KERAAL CTK and its Vicon as perfect input only
    section = bench.markdown(res, "python bench/pose_fidelity.py --docs docs/results.md")
    assert section.startswith(bench.BEGIN) and section.endswith(bench.END)
    assert "| robot, kinematic retargeter: pooled |" in section and "KERAAL CTK Vicon, filter none" in section
    doc = tmp_path / "results.md"
    doc.write_text("# Results\n\nbefore\n")
    bench.write_docs(doc, section)
    bench.write_docs(doc, section.replace("KERAAL CTK, Kinect v2", "KERAAL CTK (again), Kinect v2"))
    text = doc.read_text()
    assert text.startswith("# Results\n\nbefore\n") and text.count(bench.BEGIN) == 1
    assert "(again)" in text
