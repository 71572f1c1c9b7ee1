"""A run's score as the worker records it: the core's default (the mean over the last quarter of
training), and a missing consecutive-successes value reported, not read as 0."""

from __future__ import annotations

from pathlib import Path

import pytest

from tactile.learn.metrics import MetricsLog, successes_curve
from tactile.shared import analysis, core


def test_the_recorded_score_weighs_the_end_of_training_not_the_start() -> None:
    # A curve that starts high, collapses, and ends at 1: the study's mean of the smoothed curve
    # is pulled up by the first epochs; the default score is where the run ended.
    curve = [10.0] * 20 + [1.0] * 180
    sc = core.curve_summary(curve)
    assert sc["score_kind"] == "tail"
    assert sc["score"] == pytest.approx(1.0)
    assert analysis.score(curve, 50, "mean") == pytest.approx(sc["auc_per_epoch"])
    assert sc["auc_per_epoch"] > 1.5


def test_a_missing_consecutive_successes_is_an_error_naming_the_epochs(tmp_path: Path) -> None:
    rows = [{"epoch": 1, "consecutive_successes": 0.5}, {"epoch": 2, "consecutive_successes": None}, {"epoch": 3}]
    with pytest.raises(ValueError, match=r"at 2 epoch\(s\): 2, 3"):
        successes_curve(rows, tmp_path / "m.jsonl")
    assert successes_curve(rows[:1], tmp_path / "m.jsonl") == [0.5]


def test_a_torn_last_metrics_line_is_skipped_and_a_bad_earlier_one_is_an_error(tmp_path: Path) -> None:
    log = MetricsLog(tmp_path / "metrics.jsonl")
    log.path.write_text('{"epoch": 1}\n{"epoch": 2}\n{"epoch": 3, "consec')
    assert [r["epoch"] for r in log.read()] == [1, 2]
    log.path.write_text('{"epoch": 1}\n{"epoch": 2, "consec\n{"epoch": 3}\n')
    with pytest.raises(ValueError, match=r"metrics.jsonl:2: not a JSON line"):
        log.read()
    with pytest.raises(ValueError, match=r"metrics.jsonl:2"):
        log.truncate_after(3)  # a resume does not rewrite the file without the line
    assert log.path.read_text().count("\n") == 3
    log.path.write_text('{"epoch": 1}\n[1, 2]\n{"epoch": 3}\n')
    with pytest.raises(ValueError, match=r"metrics.jsonl:2: not a metrics record"):
        log.read()
