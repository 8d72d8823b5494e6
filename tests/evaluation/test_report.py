"""The report writes one HTML page with the figures and tables, and skips absent real data with a note."""

from __future__ import annotations

from telearm.evaluation.report import write_report


def test_report_without_shared_data(tmp_path):
    path = write_report(tmp_path / "rep", shared_data=tmp_path / "absent")
    page = path.read_text()
    for name in ("fig5", "fig6", "fig6-beta", "fig6-gamma", "fig6-delta"):
        assert (tmp_path / "rep" / f"{name}.png").stat().st_size > 1000
        assert f"<h2>{name}</h2>" in page
    assert page.count("Skipped: ../shared/data is absent") == 2
    assert "KERAAL" in page
    # pose fidelity on the shipped KERAAL take: the robot with each retargeter and the sensor's floor
    assert "KERAAL CTK: Kinect v2 against Vicon" in page and "fitted by least squares" in page
    assert "robot, kinematic retargeter: pooled" in page and "robot, paper retargeter: pooled" in page
