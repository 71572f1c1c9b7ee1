"""tactile.shared.analysis: the binding returns the Rust analysis as notebook tables."""

from __future__ import annotations

import os

# Offscreen rendering on a headless machine; MuJoCo reads this when it is first imported.
os.environ.setdefault("MUJOCO_GL", "osmesa")

import math
import random
from pathlib import Path

import numpy as np
import pytest

from tactile.shared import analysis, core


def test_smooth_and_score_match_the_worker_result() -> None:
    curve = [float(i % 7) for i in range(120)]
    summary = core.curve_summary(curve)
    assert math.isclose(analysis.score(curve, 50), summary["score"])
    assert math.isclose(analysis.score(curve, 50, "mean"), summary["auc_per_epoch"])
    assert math.isclose(analysis.score(curve, 50, "final"), summary["smoothed_final"])
    assert math.isclose(analysis.smooth(curve, 50)[-1], summary["smoothed_final"])
    assert analysis.score([], 50) is None
    with pytest.raises(ValueError, match="kind"):
        analysis.score(curve, 50, "median")


def test_study_estimator_hand_computed_example() -> None:
    runs = [
        {"regions": ["FFdis", "MFdis"], "seed": 0, "score": 10.0},
        {"regions": ["FFdis", "MFdis"], "seed": 1, "score": 14.0},
        {"regions": ["MFdis", "RFdis"], "seed": 0, "score": 18.0},
        {"regions": ["FFdis", "RFdis", "LFdis"], "seed": 0, "score": 24.0},
    ]
    res = analysis.importance(runs, bootstrap=20)
    rows = {r["region"]: r for r in analysis.region_table(res)}
    assert rows["FFdis"]["study_mean"] == 18.0
    assert rows["MFdis"]["study_normalised"] == 0.0
    assert rows["LFdis"]["study_normalised"] == 1.0
    assert rows["THdis"]["study_mean"] is None
    assert math.isclose(res["importance"]["study"]["range_pct_of_min"], 60.0)
    assert analysis.best_table(res)[0]["regions"] == "FFdis+RFdis+LFdis"


def test_additive_model_finds_a_planted_best_region() -> None:
    rng = random.Random(0)
    names = core.region_names()
    runs = []
    for _ in range(60):
        regs = rng.sample(names, 5)
        base = 20.0 + 3.0 * ("THpalm" in regs) - 2.0 * ("FFmid" in regs)
        for seed in range(2):
            runs.append({"regions": regs, "seed": seed, "score": base + rng.gauss(0, 0.3)})
    res = analysis.importance(runs, bootstrap=100, top_k=3)
    rows = {r["region"]: r for r in analysis.region_table(res)}
    assert rows["THpalm"]["rank"] == 1 and rows["THpalm"]["p_top_k"] > 0.9
    assert rows["FFmid"]["rank"] == 19
    centred = 3.0 - (3.0 - 2.0) / 19  # effects are reported centred on the mean effect
    assert rows["THpalm"]["effect_lo"] <= centred <= rows["THpalm"]["effect_hi"]
    assert res["importance"]["additive"]["runs_used"] == 120


def test_scores_csv_and_bad_input(tmp_path: Path) -> None:
    p = tmp_path / "s.csv"
    p.write_text("config,object,seed,score\nTHdis+FFdis,tennis,0,1.5\nMFdis+FFdis,tennis,0,2.5\nMFdis+THdis,tennis,0,3\n")
    rows = analysis.read_scores_csv(p)
    assert rows[0]["regions"] == ["FFdis", "THdis"] and rows[0]["line"] == 2
    res = analysis.importance_from_csv(p, bootstrap=10)
    assert set(res) == {"tennis"}
    p.write_text("config,object,seed,score\nTHdis+FFtip,tennis,0,1.5\n")
    with pytest.raises(ValueError, match=r"s.csv:2: unknown region `FFtip`"):
        analysis.read_scores_csv(p)
    with pytest.raises(ValueError, match="not a sweep store"):
        analysis.report(tmp_path)


def test_handpaint_colours_follow_the_scale() -> None:
    from tactile.sim import handpaint

    assert handpaint.colour(0.0) == pytest.approx((68 / 255, 1 / 255, 84 / 255))
    assert handpaint.colour(1.0) == pytest.approx((253 / 255, 231 / 255, 37 / 255))
    with pytest.raises(ValueError, match="unknown regions"):
        from tactile.sim.scene import ObjectSpec, build_scene

        model, _ = build_scene(ObjectSpec.from_catalog("tennis"))
        handpaint.paint(model, {"FFtip": 0.5})


def test_handpaint_renders_a_png(tmp_path: Path) -> None:
    from tactile.sim import handpaint

    values = {n: i / 18 for i, n in enumerate(core.region_names())}
    values["FFdis"] = None
    try:
        img = handpaint.render(values, width=320, height=240)
    except RuntimeError as e:  # no OpenGL context on this machine
        pytest.skip(f"offscreen rendering unavailable ({e}); install OSMesa: apt-get install libosmesa6")
    assert img.shape == (240, 320, 3)
    # The painted patches bring the scale's colours: the best region's yellow is in the image.
    yellow = (np.abs(img.astype(int) - np.array([253, 231, 37])).sum(axis=2) < 60).sum()
    assert yellow > 20, yellow
    out = tmp_path / "hand.png"
    handpaint.write_png(str(out), img)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_from_tactile_import_analysis_loads_a_stores_runs_and_curves(tmp_path):
    """The documented call: ``from tactile import analysis; analysis.runs_table(store)``."""
    import json

    from tactile import analysis as top

    from dummy_env import make_spec

    store = tmp_path / "store"
    for seed, level in [(0, 2.0), (1, 3.0)]:
        spec = make_spec(seed=seed, epochs=3)
        run = store / "runs" / spec["run_id"]
        run.mkdir(parents=True)
        (run / "spec.json").write_text(json.dumps(spec))
        (run / "result.json").write_text(json.dumps({"score": level, "score_kind": "tail"}))
        lines = [json.dumps({"epoch": e, "consecutive_successes": level * e / 3}) for e in (1, 2, 3)]
        (run / "metrics.jsonl").write_text("\n".join(lines) + "\n" + '{"epoch": 4, "consec')
    rows = top.runs_table(store, frame="rows")
    assert len(rows) == 6, "three epochs per run; the torn last line is left out"
    assert {r["seed"] for r in rows} == {0, 1} and all(r["label"] == "FFdis+THdis" for r in rows)
    assert [r["consecutive_successes"] for r in rows if r["seed"] == 1] == [1.0, 2.0, 3.0]
    runs = top.runs_table(store, metrics=False, frame="rows")
    assert sorted(r["score"] for r in runs) == [2.0, 3.0]
    assert top.report is analysis.report, "the report's functions are the same ones"
    with pytest.raises(FileNotFoundError, match="not a sweep store"):
        top.runs_table(tmp_path / "nowhere")
    with pytest.raises(ValueError, match="frame must be"):
        top.runs_table(store, frame="excel")
