"""The MuJoCo-painted hand: seen from the palm side with the whole hand in view, a neutral
background, patches in the scale's colours where the regions are projected, skin elsewhere, and a
run's mean forces read from its recorded episodes."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "osmesa")

from tactile.episodes import handforces
from tactile.episodes.recording import EpisodeRecorder
from tactile.shared import core
from tactile.sim import handpaint

from dummy_env import make_frame

W, H = 360, 400


@pytest.fixture(scope="module")
def painted() -> tuple[np.ndarray, dict]:
    values: dict[str, float | None] = {n: None for n in core.region_names()}
    values.update({"MFdis": 1.0, "FFprox": 0.0, "THdis": 0.5})
    try:
        return handpaint.render_labelled(values, width=W, height=H)
    except RuntimeError as e:  # no OpenGL context on this machine
        pytest.skip(f"offscreen rendering unavailable ({e}); install OSMesa: apt-get install libosmesa6")


def near(img: np.ndarray, uv: list[float], rgb: tuple[float, float, float], tol: float) -> bool:
    """Whether the pixels around ``uv`` are, on average, within ``tol`` of ``rgb`` (0-255)."""
    u, v = int(round(uv[0])), int(round(uv[1]))
    patch = img[max(v - 2, 0) : v + 3, max(u - 2, 0) : u + 3].reshape(-1, 3).astype(float)
    return bool(np.abs(patch.mean(axis=0) - np.array(rgb)).max() < tol)


def test_the_whole_hand_is_in_view_on_a_neutral_background(painted) -> None:
    img, where = painted
    assert img.shape == (H, W, 3) and where["size"] == [W, H]
    for corner in (img[0, 0], img[0, -1], img[-1, -1]):
        assert tuple(int(c) for c in corner) == handpaint.BACKGROUND
    # Every region projects inside the image (the hand is framed), the fingertips above the palm.
    pos = where["regions"]
    assert all(pos[n] is not None for n in core.region_names()), pos
    for f in ("FF", "MF", "RF", "LF"):
        assert pos[f"{f}dis"][1] < pos[f"{f}mid"][1] < pos[f"{f}prox"][1] < pos[f"{f}palm"][1] + 1, (f, pos)
    # Seen from the palm side of a right hand, the thumb is on the right, the little finger on the left.
    assert pos["LFdis"][0] < pos["RFdis"][0] < pos["MFdis"][0] < pos["FFdis"][0] < pos["THdis"][0], pos
    # Only the palm and the fingers are drawn: below the palm (where the wrist and its mount
    # were) is background.
    below_palm = int(max(pos[f"{f}palm"][1] for f in ("FF", "MF", "RF", "LF")) + 0.3 * H)
    bottom = img[min(below_palm, H - 8) :]
    assert (np.abs(bottom.astype(int) - np.array(handpaint.BACKGROUND)).sum(axis=2) <= 30).mean() > 0.98
    # The hand fills a good part of the picture.
    drawn = (np.abs(img.astype(int) - np.array(handpaint.BACKGROUND)).sum(axis=2) > 30).mean()
    assert drawn > 0.2, drawn


def test_patches_have_the_scale_colours_and_other_links_are_skin(painted) -> None:
    img, where = painted
    pos = where["regions"]
    yellow = tuple(c * 255 for c in handpaint.colour(1.0))
    purple = tuple(c * 255 for c in handpaint.colour(0.0))
    teal = tuple(c * 255 for c in handpaint.colour(0.5))
    assert near(img, pos["MFdis"], yellow, 60), img[int(pos["MFdis"][1]), int(pos["MFdis"][0])]
    assert near(img, pos["FFprox"], purple, 60), img[int(pos["FFprox"][1]), int(pos["FFprox"][0])]
    assert near(img, pos["THdis"], teal, 60), img[int(pos["THdis"][1]), int(pos["THdis"][0])]
    # An unpainted region shows the hand's skin: warm (red > green > blue) and light.
    r, g, b = img[int(pos["RFmid"][1]), int(pos["RFmid"][0])].astype(int)
    assert r > 170 and r >= g > b, (r, g, b)
    assert where["values"]["MFdis"] == 1.0 and where["values"]["RFmid"] is None


def test_jobs_write_the_png_and_where_the_regions_are(tmp_path: Path, painted) -> None:
    out = tmp_path / "hand.png"
    handpaint.run_jobs([{"values": {"THdis": 0.3}, "out": str(out), "object": "golf", "scale": "importance"}])
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    side = json.loads((tmp_path / "hand.png.json").read_text())
    assert side["size"] == [720, 800] and side["scale"] == "importance" and len(side["regions"]) == 19


def test_mean_forces_of_a_run_come_from_its_episodes(tmp_path: Path) -> None:
    run = tmp_path / "run"
    (run / "episodes").mkdir(parents=True)
    rng = np.random.default_rng(0)
    expected = np.zeros(19)
    steps = 0
    for e in range(2):
        with EpisodeRecorder(run / "episodes" / f"episode_{e:03d}.mcap", {"run_id": "r", "config": "FFdis+THdis", "object": "tennis", "seed": "0"}) as rec:
            for step in range(5):
                frame = make_frame(step, rng)
                rec.add_step(frame, np.zeros(20, dtype=np.float32), {"dist": 0.0}, goal_reached=False, dropped=False)
                expected += np.linalg.norm(frame["region_wrench"][:, :3], axis=1)
                steps += 1
    forces, n, names_read = handforces.mean_forces(run)
    assert n == steps == 10 and names_read == ["episode_000.mcap", "episode_001.mcap"]
    names = core.region_names()
    # FFdis and THdis are the sensed regions of the dummy frames; the others are not painted.
    assert forces["FFdis"] == pytest.approx(expected[names.index("FFdis")] / steps, rel=1e-5)
    assert forces["THdis"] == pytest.approx(expected[names.index("THdis")] / steps, rel=1e-5)
    assert all(forces[n] is None for n in names if n not in ("FFdis", "THdis"))
    with pytest.raises(ValueError, match="spec.json: missing"):
        handforces.force_job(str(run), str(tmp_path / "f.png"))
    (run / "spec.json").write_text(json.dumps({"object": {"name": "tennis"}}))
    job = handforces.force_job(str(run), str(tmp_path / "f.png"))
    assert max(v for v in job["values"].values() if v is not None) == pytest.approx(1.0)
    assert job["range"][1] == pytest.approx(max(forces["FFdis"], forces["THdis"]))
    with pytest.raises(ValueError, match="no recorded episodes"):
        handforces.mean_forces(tmp_path)
    # As a job of `tactile report`: the render and, beside it, the scale in newtons.
    try:
        handforces.run_jobs([{"run": str(run), "out": str(tmp_path / "forces.png"), "size": [W, H]}])
    except RuntimeError as e:  # no OpenGL context on this machine
        pytest.skip(f"offscreen rendering unavailable ({e}); install OSMesa: apt-get install libosmesa6")
    side = json.loads((tmp_path / "forces.png.json").read_text())
    assert side["range"] == pytest.approx([0.0, job["range"][1]]) and "newton" not in side["scale"] and "(N)" in side["scale"]
    assert side["values"]["RFmid"] is None and side["values"]["FFdis"] is not None
    # Which episodes the figure averages, for its caption.
    assert side["episodes"] == ["episode_000.mcap", "episode_001.mcap"] and side["steps"] == 10
    assert side["size"] == [W, H]
