"""A run's score as the worker records it: the core's default (the mean over the last quarter of
training), and a missing consecutive-successes value reported, not read as 0."""

from __future__ import annotations

from pathlib import Path

import pytest

from tactile.learn.metrics import successes_curve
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
