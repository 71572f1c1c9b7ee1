"""Recorded episodes and learning curves in the Rerun viewer (``tactile view``).

``python -m tactile.episodes.viewer RUN_DIR|EPISODE.mcap [more ...] [--epoch E] [--episode N]
[--save FILE.rrd] [--curves]`` reads an episode with ``tactile.episodes.reader.read_episode`` (plus the
``/tf`` transforms) and logs it with the Rerun SDK, then either writes a ``.rrd`` file (``--save``,
no display needed) or spawns the viewer (a separate ``rerun`` process) and streams to it.

The recording (application id ``tactile``):

- timelines ``step`` (control step, sequence) and ``sim_time`` (simulated time since the reset);
  learning curves use the timelines ``epoch`` and ``env_steps``;
- ``world``: Z up, metres, the MuJoCo world frame;
- ``world/hand/<body>`` (e.g. ``world/hand/ffdistal``): the body's visual meshes (the STL files of
  the installed ``gymnasium_robotics`` package, from the compiled scene) logged once, posed per
  step by the recorded world -> body transform;
- ``world/object``: the object pose per step; ``world/object/shape`` (sphere, ellipsoid or box of
  its MuJoCo size) and ``world/object/com`` (its centre of mass, nominal) in the object frame;
- ``world/target``: the target pose per step; ``world/target/shape`` a translucent ghost;
- ``world/regions/<region>``: the region's box in the region frame, coloured by force magnitude
  (blue-grey 0 N, yellow at half of ``--force-full``, red at ``--force-full``; faint grey for
  regions the run's configuration does not sense);
- ``world/forces/<region>``: an arrow from the region centre along the measured force (world
  frame, ``--arrow-m-per-n`` m per N, capped at ``--arrow-max``), per sensed region;
- ``plots/force/<region>``: force magnitude (N) of every region per step;
- ``plots/sensed/<region>``: per sensed region, the reading as the policy observed it (after the
  sensing model's delay, noise, saturation and quantisation; ``tactile.episodes.messages.sensed_scalar``:
  |F| under ``wrench6`` and ``force3``, F_n under ``normal``, |F| under ``magnitude``, 0 or 1 under
  ``binary``), for recordings that carry it;
- ``plots/reward/<term>`` and ``plots/reward/total``; ``plots/error/rotation`` (rad) and
  ``plots/error/position`` (m); ``plots/events/success`` (successes so far) and
  ``plots/events/drop`` as markers at the steps they happen; ``events``: the episode's log lines;
- ``curves/<metric>/<run>``: every numeric column of the run's ``metrics.jsonl``;
- recording properties ``run`` (run id, configuration, regions, object, seed, epoch, episode),
  ``episode`` (steps, successes, drops, return, simulated time) and ``sensing`` (the encoding and
  the run's other sensing settings).

Exit codes: 0 done, 2 bad input (the message says what to do), 1 an unexpected error.
Rerun's anonymous usage analytics are switched off for this process and everything it starts
(``analytics_off_env``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import shutil
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from tactile.episodes.colours import INACTIVE_RGBA, force_rgb
from tactile.episodes.messages import sensed_label, sensed_scalar
from tactile.shared import core, quat
from tactile.shared.runfolder import RunPaths

if TYPE_CHECKING:
    from tactile.episodes.reader import Episode

APP_ID = "tactile"
VIEWER_FLUSH_TIMEOUT_S = 60.0
"""Longest wait for the spawned viewer to take the data."""
RECORD_HINT = "record one with `python -m tactile evaluate --run-dir {run} --episodes 1 --record` (it needs a checkpoint)"


class BadInput(Exception):
    """A problem the user can fix; the message says how."""


# -- analytics ------------------------------------------------------------------------------


def analytics_off_env(env: dict[str, str] | None = None) -> dict[str, str]:
    """``env`` (default ``os.environ``) changed so that Rerun sends no usage analytics.

    Rerun 0.41 (``re_analytics``) creates no analytics pipeline when the variable ``CI`` is set
    (any value) or the user's config (``rerun analytics disable``) says so, unless
    ``FORCE_RERUN_ANALYTICS`` is truthy. So: set ``CI`` if unset, remove the force switch. The
    Python SDK itself sends nothing; the ``rerun`` viewer and CLI do, and they inherit this."""
    out = dict(os.environ if env is None else env)
    out.setdefault("CI", "1")
    out.pop("FORCE_RERUN_ANALYTICS", None)
    return out


def disable_analytics_here() -> None:
    """Apply ``analytics_off_env`` to this process (children inherit it)."""
    os.environ.update(analytics_off_env())
    os.environ.pop("FORCE_RERUN_ANALYTICS", None)


# -- finding episodes -------------------------------------------------------------------------


@dataclass
class Run:
    """A run folder (or an episode file without one)."""

    root: Path | None
    spec: dict[str, Any] | None = None
    label: str = ""

    @property
    def name(self) -> str:
        if self.spec and self.spec.get("run_id"):
            return str(self.spec["run_id"])
        return self.root.name if self.root is not None else "episode"


def load_run(root: Path) -> Run:
    spec = None
    p = RunPaths(root).spec
    if p.is_file():
        try:
            spec = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, ValueError) as e:
            raise BadInput(f"{p} is not readable JSON ({e}); the run folder is damaged") from e
    label = ""
    if spec:
        cfg = spec.get("config")
        label = str(cfg.get("label") or cfg.get("id") or "") if isinstance(cfg, dict) else str(cfg or "")
        obj = spec.get("object")
        oname = obj.get("name") if isinstance(obj, dict) else obj
        label = "/".join(x for x in (label, str(oname or ""), f"seed {spec.get('seed')}" if "seed" in spec else "") if x)
    return Run(root=root, spec=spec, label=label or root.name)


def choose_episode(run_dir: Path, epoch: int | None, episode: int | None) -> Path:
    """The episode file of ``run_dir``: the latest epoch unless ``epoch``; episode 0 unless given."""
    files = RunPaths(run_dir).episode_files()
    if not files:
        partial = RunPaths(run_dir).unfinished_episodes()
        extra = f" ({len(partial)} unfinished {core.EPISODE_SUFFIX}.tmp file(s): the recording was interrupted)" if partial else ""
        raise BadInput(f"{run_dir} has no recorded episodes (no {core.episode_file(0, 0)}-like files in its episodes folder){extra}; " + RECORD_HINT.format(run=run_dir))
    epochs = sorted({e for e, _, _ in files})
    if epoch is None:
        epoch = epochs[-1]
    at_epoch = [(n, p) for e, n, p in files if e == epoch]
    if not at_epoch:
        raise BadInput(f"{run_dir} has no episode of epoch {epoch}; recorded epochs: {', '.join(map(str, epochs))}")
    if episode is None:
        return at_epoch[0][1]
    for n, p in at_epoch:
        if n == episode:
            return p
    raise BadInput(f"{run_dir} has no episode {episode} at epoch {epoch}; recorded: {', '.join(str(n) for n, _ in at_epoch)}")


def resolve(path: Path, epoch: int | None, episode: int | None, need_episode: bool) -> tuple[Run, Path | None]:
    """A command-line path (run folder or ``.mcap`` file) as a run and its chosen episode."""
    if not path.exists():
        raise BadInput(f"{path} does not exist; give a run folder (results/<sweep>/runs/<run id>) or an episode .mcap file")
    if path.is_file():
        if path.suffix != core.EPISODE_SUFFIX:
            raise BadInput(f"{path} is not an episode file ({core.EPISODE_SUFFIX}) or a run folder")
        root = path.parent.parent if RunPaths(path.parent.parent).episodes == path.parent else None
        run = load_run(root) if root is not None and (RunPaths(root).spec).is_file() else Run(root=None, label=path.stem)
        return run, path
    if (path / "index.sqlite").is_file() or (path / "runs").is_dir():
        raise BadInput(f"{path} is a sweep store; pick a run: `tactile view {path} --run RUN_ID` (`tactile view {path}` lists them)")
    if not RunPaths(path).spec.is_file() and not RunPaths(path).episodes.is_dir() and not RunPaths(path).metrics.is_file():
        raise BadInput(f"{path} is not a run folder (no spec.json, episodes/ or metrics.jsonl)")
    run = load_run(path)
    return run, (choose_episode(path, epoch, episode) if need_episode else None)


# -- reading ----------------------------------------------------------------------------------


def load_episode(path: Path) -> Episode:
    """``read_episode`` with ``tf``; a damaged or empty file is a ``BadInput``."""
    from tactile.episodes.reader import read_episode

    try:
        ep = read_episode(path, transforms=True)
    except BadInput:
        raise
    except Exception as e:
        raise BadInput(
            f"{path} is not a readable episode ({type(e).__name__}: {e}); the file is damaged or "
            f"was not written by tactile.episodes.recording. Record the episode again "
            f"(`python -m tactile evaluate --run-dir RUN_DIR --episodes 1 --record`); "
            f"`rerun mcap check {path.name}` tells more"
        ) from e
    if not ep.steps:
        raise BadInput(f"{path} holds no steps (an empty episode); " + RECORD_HINT.format(run="RUN_DIR"))
    return ep


# -- colours ---------------------------------------------------------------------------------


def force_colors(magnitude: np.ndarray, full_n: float, active: bool) -> np.ndarray:
    """RGBA uint8 per force magnitude: blue-grey at 0, yellow at ``full_n / 2``, red at
    ``full_n`` and above; faint grey for a region that is not sensed."""
    m = np.asarray(magnitude, dtype=np.float64)
    out = np.zeros((len(m), 4), dtype=np.uint8)
    if not active:
        out[:] = np.round(255 * np.array(INACTIVE_RGBA))
        return out
    out[:, :3] = np.round(255 * force_rgb(m, full_n))
    out[:, 3] = 200
    return out


HAND_COLOR = (178, 180, 188, 255)
OBJECT_COLOR = (216, 242, 51, 255)
TARGET_COLOR = (77, 230, 102, 90)


# -- logging ----------------------------------------------------------------------------------


@dataclass
class Style:
    force_full_n: float = 5.0
    arrow_m_per_n: float = 0.01
    arrow_max_m: float = 0.05


@dataclass
class LoggedEpisode:
    """What was logged (for messages and tests)."""

    steps: int
    entities: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)


def _short(body: str) -> str:
    return body.split(":", 1)[1] if ":" in body else body


def _path(*parts: str) -> str:
    import rerun as rr

    return "/".join(rr.escape_entity_path_part(p) for p in parts)


def slug(text: str) -> str:
    """An entity path part without characters that need escaping (``FFdis+THdis/tennis/seed 0``
    -> ``FFdis_THdis_tennis_seed_0``)."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_") or "run"


def _rotate_xyzw(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors ``v[T, 3]`` by unit quaternions ``q[T, 4]`` in Foxglove's (x, y, z, w) order."""
    return quat.rotate(q[:, [3, 0, 1, 2]], v)


def _scene_spec(run: Run, ep: Episode) -> dict[str, Any] | None:
    """A spec with an ``object`` to rebuild the scene: the run's spec, else the episode's
    ``tactile.run`` metadata, else ``None``."""
    if run.spec and isinstance(run.spec.get("object"), dict):
        return run.spec
    meta = ep.metadata.get("tactile.run", {})
    try:
        obj = json.loads(meta.get("object", ""))
        if isinstance(obj, dict):
            return {"object": obj}
    except ValueError:
        pass
    return None


def log_episode(rec: Any, run: Run, ep: Episode, style: Style) -> LoggedEpisode:
    """Log one decoded episode (``load_episode``) into the recording stream ``rec``: the scene, the
    hand, the object and target, the regions with their forces, the time series and the events."""
    import rerun as rr

    log = _EpisodeLog(rec, ep)
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    spec = _scene_spec(run, ep)
    geo = _load_geometry(run, spec, log.out)
    log.hand(geo)
    log.object_and_target(geo, spec)
    log.regions(geo, style)
    log.sensed()
    log.series()
    log.events()
    return log.out


def _load_geometry(run: Run, spec: dict[str, Any] | None, out: LoggedEpisode) -> Any:
    """The scene geometry from the run's compiled MuJoCo model (or one rebuilt), ``None`` without."""
    from tactile.episodes.viewer_meshes import load_scene_model, scene_geometry

    mj_model, source, warnings = load_scene_model(run.root, spec)
    if mj_model is None and spec is None:
        # The hand does not depend on the object: any catalog object gives its meshes.
        mj_model, source, more = load_scene_model(None, {"object": {"name": core.DEFAULT_OBJECT}})
        warnings += more
        if mj_model is not None:
            warnings.append("the run's object is unknown here (no spec.json or run metadata): the centre of mass is not shown")
    out.warnings += warnings
    return scene_geometry(mj_model, source) if mj_model is not None else None


class _EpisodeLog:
    """One episode being logged: the stream, the step and sim-time index columns, the per-step
    poses from ``/tf`` (aligned to the steps by log time) and what was logged."""

    def __init__(self, rec: Any, ep: Episode) -> None:
        import rerun as rr

        self.rr, self.rec, self.ep = rr, rec, ep
        self.steps = ep.steps
        n = len(self.steps)
        self.out = LoggedEpisode(steps=n)
        step_idx = np.array([s["step"] for s in self.steps], dtype=np.int64)
        self.step_idx = step_idx if len(set(step_idx.tolist())) == n else np.arange(n, dtype=np.int64)
        self.sim_t = np.array([s["time"] for s in self.steps], dtype=np.float64)
        self.log_t = [s["log_time_ns"] for s in self.steps]
        self.index = [rr.TimeColumn("step", sequence=self.step_idx), rr.TimeColumn("sim_time", duration=self.sim_t)]
        self.frames = [ep.tf.get(t, {}) for t in self.log_t]

    def send(self, path: str, columns: Any, rows: np.ndarray | None = None) -> None:
        """Per-step columns at ``path`` (``rows``: only those steps)."""
        rr = self.rr
        idx = self.index if rows is None else [rr.TimeColumn("step", sequence=self.step_idx[rows]), rr.TimeColumn("sim_time", duration=self.sim_t[rows])]
        self.rec.send_columns(path, indexes=idx, columns=columns)
        self.out.entities.append(path)

    def pose(self, child: str) -> tuple[np.ndarray, np.ndarray] | None:
        """Positions and (x, y, z, w) orientations of frame ``child`` in every step, if it has one in each."""
        if not all(child in f for f in self.frames):
            return None
        pos = np.array([f[child][0] for f in self.frames], dtype=np.float64)
        return pos, quat.normalize(np.array([f[child][1] for f in self.frames], dtype=np.float64))

    def hand(self, geo: Any) -> None:
        """The hand's bodies: their meshes posed per step (points where there is no mesh)."""
        rr, rec = self.rr, self.rec
        model = self.ep.model
        body_names = model.get("body_names") or sorted({c for f in self.frames for c in f if c.startswith("robot0:")})
        missing_mesh = []
        for body in body_names:
            p = self.pose(body)
            if p is None:
                self.out.warnings.append(f"body {body} has no transform in every step; not drawn")
                continue
            path = _path("world", "hand", _short(body))
            mesh = geo.bodies.get(body) if geo is not None else None
            if mesh is not None:
                rec.log(path, rr.Mesh3D(vertex_positions=mesh.vertices, triangle_indices=mesh.triangles, vertex_normals=mesh.normals, albedo_factor=HAND_COLOR), static=True)
            elif geo is not None and geo.bodies:
                continue  # a body without visual geometry (the hand mount)
            else:
                missing_mesh.append(body)
                rec.log(path, rr.Points3D([[0.0, 0.0, 0.0]], radii=0.006, colors=[HAND_COLOR]), static=True)
            self.send(path, rr.Transform3D.columns(translation=p[0], quaternion=p[1]))
        if missing_mesh:
            self.out.warnings.append(f"no hand meshes (no compiled scene): {len(missing_mesh)} bodies drawn as points")

    def object_and_target(self, geo: Any, spec: dict[str, Any] | None) -> None:
        """The object (solid) and the target (a translucent ghost of the same shape), and the
        object's centre of mass when the run's object is known."""
        rr, rec, ep = self.rr, self.rec, self.ep
        model = ep.model
        shape = model.get("object_shape", "sphere")
        size = np.array(model.get("object_size", [0.03, 0, 0]), dtype=np.float64)
        half = np.full(3, size[0]) if shape == "sphere" else size
        gpos = geo.object_geom_pos if geo is not None else np.zeros(3)
        gq = geo.object_geom_quat if geo is not None else np.array([1.0, 0, 0, 0])
        gq_xyzw = [gq[1], gq[2], gq[3], gq[0]]
        for name, color in (("object", OBJECT_COLOR), ("target", TARGET_COLOR)):
            p = self.pose(name)
            if p is None:
                recorded = ep.object_pose if name == "object" else ep.target_pose
                p = (recorded["position"], quat.normalize(recorded["orientation_xyzw"]))
                if len(p[0]) != len(self.steps):
                    self.out.warnings.append(f"no {name} pose in every step; {name} not drawn")
                    continue
            path = _path("world", name)
            shape_path = path + "/shape"
            fill = rr.components.FillMode.Solid if name == "object" else rr.components.FillMode.TransparentFillMajorWireframe
            if shape == "box":
                rec.log(shape_path, rr.Boxes3D(half_sizes=[half], centers=[gpos], quaternions=[gq_xyzw], colors=[color], fill_mode=fill), static=True)
            else:
                rec.log(shape_path, rr.Ellipsoids3D(half_sizes=[half], centers=[gpos], quaternions=[gq_xyzw], colors=[color], fill_mode=fill, line_radii=[0.0004]), static=True)
            self.send(path, rr.Transform3D.columns(translation=p[0], quaternion=p[1]))
            self.out.entities.append(shape_path)
        com = geo.object_com if geo is not None and spec is not None else None
        if com is not None:
            rec.log("world/object/com", rr.Points3D([com], radii=0.004, colors=[(230, 40, 40)], labels=["CoM"]), static=True)
            self.out.entities.append("world/object/com")

    def regions(self, geo: Any, style: Style) -> None:
        """Region boxes coloured by force, and arrows along the force of the sensed ones."""
        rr, rec = self.rr, self.rec
        names = self.steps[0]["region_names"]
        active = np.asarray(self.steps[0]["active"], dtype=bool)
        wrench = np.stack([s["region_wrench"] for s in self.steps])  # [T, R, 6]
        fmag = np.linalg.norm(wrench[:, :, :3], axis=2)
        region_half = geo.region_half_size if geo is not None else {}
        if not region_half:
            region_half = {r.name: np.asarray(r.half_size, dtype=np.float64) for r in core.regions()}
        for i, name in enumerate(names):
            p = self.pose(core.REGION_SITE_PREFIX + name)
            if p is None:
                self.out.warnings.append(f"region {name} has no frame in every step; not drawn")
                continue
            h = region_half.get(name, np.full(3, 0.008))
            path = _path("world", "regions", name)
            rec.log(path, rr.Boxes3D(half_sizes=[h], fill_mode="solid", labels=[name], show_labels=False), static=True)
            self.send(path, rr.Transform3D.columns(translation=p[0], quaternion=p[1]))
            rec.send_columns(path, indexes=self.index, columns=rr.Boxes3D.columns(colors=force_colors(fmag[:, i], style.force_full_n, bool(active[i]))))
            if active[i]:
                f_world = _rotate_xyzw(p[1], wrench[:, i, :3])
                m = np.linalg.norm(f_world, axis=1, keepdims=True)
                length = np.minimum(m * style.arrow_m_per_n, style.arrow_max_m)
                vec = np.where(m > 1e-9, f_world / np.where(m > 1e-9, m, 1.0) * length, 0.0)
                fpath = _path("world", "forces", name)
                rec.log(fpath, rr.Arrows3D.from_fields(colors=[(235, 50, 25)], radii=[0.0012]), static=True)
                rec.send_columns(fpath, indexes=self.index, columns=rr.Arrows3D.columns(vectors=vec, origins=p[0]))
                self.out.entities.append(fpath)
        for i, name in enumerate(names):
            path = _path("plots", "force", name)
            rec.log(path, rr.SeriesLines(names=[f"{name}{'' if active[i] else ' (not sensed)'} N"], widths=[1.5]), static=True)
            self.send(path, rr.Scalars.columns(scalars=fmag[:, i]))

    def sensed(self) -> None:
        """Per sensed region, its reading as the policy observed it (``sensed_scalar`` of
        ``region_sensed``), next to the clean force of ``plots/force``; nothing for a recording
        without readings."""
        rr, rec, steps = self.rr, self.rec, self.steps
        if any(s["region_sensed"] is None for s in steps):
            return
        names = steps[0]["region_names"]
        active = np.asarray(steps[0]["active"], dtype=bool)
        reading = sensed_scalar(np.stack([s["region_sensed"] for s in steps]))  # [T, R]
        encoding = self.ep.tactile_encoding
        label, unit = sensed_label(encoding)
        for i, name in enumerate(names):
            if not active[i]:
                continue
            path = _path("plots", "sensed", name)
            rec.log(path, rr.SeriesLines(names=[f"{name} {label} ({encoding or 'encoding not recorded'}, {unit})"], widths=[1.5]), static=True)
            self.send(path, rr.Scalars.columns(scalars=reading[:, i]))

    def series(self) -> None:
        """The reward terms and their total, the rotation and position errors, success and drop marks."""
        rr, rec, steps = self.rr, self.rec, self.steps
        for term in list(dict.fromkeys(k for s in steps for k in s["reward_terms"])):
            vals = np.array([s["reward_terms"].get(term, math.nan) for s in steps], dtype=np.float64)
            rows = np.flatnonzero(np.isfinite(vals))
            path = _path("plots", "reward", term)
            rec.log(path, rr.SeriesLines(names=[term]), static=True)
            self.send(path, rr.Scalars.columns(scalars=vals[rows]), rows)
        rec.log("plots/reward/total", rr.SeriesLines(names=["total"], widths=[2.5], colors=[(20, 20, 20)]), static=True)
        self.send("plots/reward/total", rr.Scalars.columns(scalars=np.array([s["reward"] for s in steps], dtype=np.float64)))
        derived = pose_errors(self.ep) if all(s["rot_error"] is None for s in steps) else None
        for key, name, unit in (("rot_error", "rotation", "rad"), ("pos_error", "position", "m")):
            vals = np.array([math.nan if s[key] is None else s[key] for s in steps], dtype=np.float64)
            note = ""
            if derived is not None and not np.isfinite(vals).any():
                vals, note = derived[key], ", from the poses"
            rows = np.flatnonzero(np.isfinite(vals))
            if len(rows):
                path = f"plots/error/{name}"
                rec.log(path, rr.SeriesLines(names=[f"{name} error ({unit}{note})"]), static=True)
                self.send(path, rr.Scalars.columns(scalars=vals[rows]), rows)
        goal = np.array([s["goal_reached"] for s in steps], dtype=bool)
        drop = np.array([s["dropped"] for s in steps], dtype=bool)
        rec.log("plots/events/success", rr.SeriesPoints(names=["success"], colors=[(40, 170, 60)], markers=["Diamond"], marker_sizes=[6.0]), static=True)
        rec.log("plots/events/drop", rr.SeriesPoints(names=["drop"], colors=[(220, 40, 40)], markers=["Cross"], marker_sizes=[8.0]), static=True)
        if goal.any():
            rows = np.flatnonzero(goal)
            self.send("plots/events/success", rr.Scalars.columns(scalars=np.arange(1, len(rows) + 1, dtype=np.float64)), rows)
        if drop.any():
            rows = np.flatnonzero(drop)
            self.send("plots/events/drop", rr.Scalars.columns(scalars=np.zeros(len(rows))), rows)

    def events(self) -> None:
        """The episode's log lines at their steps."""
        rr, rec = self.rr, self.rec
        by_time = {t: k for k, t in enumerate(self.log_t)}
        for e in self.ep.events:
            k = by_time.get(e["log_time_ns"])
            if k is None:
                continue
            rec.set_time("step", sequence=int(self.step_idx[k]))
            rec.set_time("sim_time", duration=float(self.sim_t[k]))
            rec.log("events", rr.TextLog(e["message"], level=e["level"]))
        if self.ep.events:
            self.out.entities.append("events")
            rec.reset_time()


def pose_errors(ep: Episode) -> dict[str, np.ndarray] | None:
    """Rotation (rad) and position (m) error of the object to the target per step, computed from
    the recorded poses with the task's own definition (``tactile.sim.task.goal_errors``), for
    recordings whose steps carry no errors. ``None`` when the poses do not cover every step."""
    o, t = ep.object_pose, ep.target_pose
    n = len(ep.steps)
    if len(o["position"]) != n or len(t["position"]) != n:
        return None
    from tactile.sim.task import goal_errors

    wxyz = lambda q: np.concatenate([q[:, 3:4], q[:, :3]], axis=1)  # noqa: E731
    pos_err, rot_err = goal_errors(o["position"], wxyz(o["orientation_xyzw"]), t["position"], wxyz(t["orientation_xyzw"]))
    return {"pos_error": np.asarray(pos_err, dtype=np.float64), "rot_error": np.asarray(rot_err, dtype=np.float64)}


def _json_or_text(value: Any) -> Any:
    """MCAP metadata values are strings: JSON where the recorder wrote a structure, else text."""
    if not isinstance(value, str):
        return value
    try:
        return json.loads(value)
    except ValueError:
        return value


def _numeric_columns(rows: list[dict[str, Any]], prefix: str = "") -> dict[str, list[tuple[int, float]]]:
    cols: dict[str, list[tuple[int, float]]] = {}
    for k, r in enumerate(rows):
        stack = [(prefix, r)]
        while stack:
            pre, d = stack.pop()
            for key, v in d.items():
                name = f"{pre}{key}"
                if isinstance(v, dict):
                    stack.append((name + ".", v))
                elif isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
                    cols.setdefault(name, []).append((k, float(v)))
    return cols


CURVE_SKIP = {"epoch", "env_steps"}


def log_curves(rec: Any, run: Run, label: str | None = None) -> list[str]:
    """Learning curves of a run (``metrics.jsonl``) as ``curves/<metric>/<run>``."""
    import rerun as rr

    if run.root is None:
        return []
    p = RunPaths(run.root).metrics
    if not p.is_file():
        return []
    rows = []
    for n, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1):
        line = line.strip()
        if not line:
            continue
        try:
            obj = json.loads(line)
        except ValueError:
            if n == len(p.read_text(encoding="utf-8").splitlines()):
                break  # a torn last line of a run that is still writing
            raise BadInput(f"{p}: line {n} is not JSON; the metrics file is damaged") from None
        if isinstance(obj, dict) and "epoch" in obj:
            rows.append(obj)
    if not rows:
        return []
    epochs = np.array([int(r["epoch"]) for r in rows], dtype=np.int64)
    env_steps = np.array([int(r.get("env_steps") or 0) for r in rows], dtype=np.int64)
    who = label or run.label or run.name
    logged = []
    for metric, pts in sorted(_numeric_columns(rows).items()):
        if metric in CURVE_SKIP:
            continue
        idx = np.array([k for k, _ in pts], dtype=np.int64)
        vals = np.array([v for _, v in pts], dtype=np.float64)
        path = _path("curves", metric, slug(who))
        rec.log(path, rr.SeriesLines(names=[who]), static=True)
        rec.send_columns(
            path,
            indexes=[rr.TimeColumn("epoch", sequence=epochs[idx]), rr.TimeColumn("env_steps", sequence=env_steps[idx])],
            columns=rr.Scalars.columns(scalars=vals),
        )
        logged.append(path)
    return logged


def send_properties(rec: Any, run: Run, ep: Episode | None, episode_path: Path | None) -> None:
    """The run's configuration, object and seed (and the episode's summary) as properties."""
    import rerun as rr

    spec = run.spec or {}
    meta = ep.metadata.get("tactile.run", {}) if ep else {}
    cfg = _json_or_text(spec.get("config", meta.get("config", "")))
    obj = _json_or_text(spec.get("object", meta.get("object", "")))
    props: dict[str, Any] = {
        "run_id": str(spec.get("run_id") or meta.get("run_id") or run.name),
        "config": cfg.get("label", cfg.get("id", "")) if isinstance(cfg, dict) else str(cfg),
        "regions": ",".join(cfg.get("regions", [])) if isinstance(cfg, dict) else "",
        "object": obj.get("name", "") if isinstance(obj, dict) else str(obj),
        "seed": str(spec.get("seed", meta.get("seed", ""))),
    }
    if isinstance(obj, dict):
        props["object_shape"] = str(obj.get("shape", ""))
        props["object_size_m"] = json.dumps(obj.get("size", []))
        props["object_mass_kg"] = str(obj.get("mass", ""))
        props["object_com_offset_m"] = json.dumps(obj.get("com_offset", [0.0, 0.0, 0.0]))
    if isinstance(cfg, dict) and cfg.get("id"):
        props["config_id"] = str(cfg["id"])
    if spec.get("sweep"):
        props["sweep"] = str(spec["sweep"])
    if ep is not None:
        props["epoch"] = str(meta.get("epoch", ""))
        props["episode"] = str(meta.get("episode", ""))
    rec.send_property("run", rr.AnyValues(**props))
    if ep is not None and ep.steps and ep.steps[0]["region_sensed"] is not None:
        rec.send_property("sensing", rr.AnyValues(**sensing_properties(spec, ep)))
    if ep is not None:
        s = ep.summary
        rec.send_property(
            "episode",
            rr.AnyValues(
                file=os.fspath(episode_path) if episode_path else "",
                steps=str(len(ep.steps)),
                successes=str(s.get("successes", int(sum(x["goal_reached"] for x in ep.steps)))),
                drops=str(s.get("drops", int(sum(x["dropped"] for x in ep.steps)))),
                episode_return=repr(float(s.get("return", sum(x["reward"] for x in ep.steps)))),
                sim_time_s=repr(float(s.get("sim_time_s", ep.steps[-1]["time"]))),
            ),
        )


SENSING_SETTINGS = ("tactile_threshold", "tactile_range", "tactile_resolution", "tactile_latency", "tactile_noise_force", "tactile_noise_torque")
"""The task settings of the sensing model besides the encoding (docs/environment.md, "Sensing models")."""


def sensing_properties(spec: dict[str, Any], ep: Episode) -> dict[str, Any]:
    """The ``sensing`` property: the encoding the recording names, what its plotted reading is, and
    the run's other sensing settings where its spec has them (a setting absent from an older
    spec.json is at its default)."""
    encoding = ep.tactile_encoding
    label, unit = sensed_label(encoding)
    props: dict[str, Any] = {"tactile_encoding": encoding or "not recorded", "plots_sensed": f"{label} ({unit}), as the policy observed it"}
    task: dict[str, Any] = spec["task"] if isinstance(spec.get("task"), dict) else {}
    for key in SENSING_SETTINGS:
        if key in task:
            props[key] = json.dumps(task[key])
    return props


def sensed_view_name(ep: Episode | None) -> str | None:
    """The title of the plot of sensed readings, ``None`` for an episode without them."""
    if ep is None or not ep.steps or ep.steps[0]["region_sensed"] is None:
        return None
    label, unit = sensed_label(ep.tactile_encoding)
    return f"as the policy senses it: {label} ({ep.tactile_encoding or 'encoding not recorded'}, {unit})"


def camera(ep: Episode | None) -> tuple[list[float], list[float]] | None:
    """An eye position and look target for the 3D view: above the palm, from the side of the
    hand, looking at the middle of the palm and the object (first step)."""
    if ep is None or not ep.steps:
        return None
    first = ep.tf.get(ep.steps[0]["log_time_ns"], {})
    palm, tip, obj = (first.get(k) for k in ("robot0:palm", "robot0:mfdistal", "object"))
    if palm is None or tip is None:
        return None
    p, t = np.array(palm[0]), np.array(tip[0])
    centre = (p + np.array(obj[0])) / 2 if obj is not None else p
    d = t - p
    d = d / (np.linalg.norm(d) or 1.0)
    up = np.array([0.0, 0.0, 1.0])
    side = np.cross(up, d)
    side = side / (np.linalg.norm(side) or 1.0)
    eye = centre + 0.26 * up + 0.3 * side - 0.1 * d
    return eye.tolist(), centre.tolist()


def blueprint(curves_only: bool, has_episode: bool, eye: tuple[list[float], list[float]] | None = None, sensed: str | None = None) -> Any:
    """The default layout; ``sensed``: the title of the sensed readings' plot (``sensed_view_name``),
    shown under the force plot when given."""
    import rerun.blueprint as rrb

    if curves_only or not has_episode:
        return rrb.Blueprint(rrb.Grid(rrb.TimeSeriesView(origin="/curves", name="learning curves")), collapse_panels=False)
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(
                origin="/world",
                name="hand",
                eye_controls=rrb.EyeControls3D(position=eye[0], look_target=eye[1], eye_up=[0.0, 0.0, 1.0]) if eye else None,
            ),
            rrb.Vertical(
                rrb.TimeSeriesView(origin="/plots/force", name="region force (N)"),
                *([rrb.TimeSeriesView(origin="/plots/sensed", name=sensed)] if sensed else []),
                rrb.TimeSeriesView(origin="/plots/reward", name="reward terms"),
                rrb.TimeSeriesView(origin="/plots/error", name="errors"),
                rrb.Horizontal(
                    rrb.TimeSeriesView(origin="/plots/events", name="success / drop"),
                    rrb.TextLogView(origin="/events", name="events"),
                ),
            ),
            column_shares=[3, 2],
        ),
        rrb.TimeSeriesView(origin="/curves", name="learning curves (timeline: epoch)"),
        collapse_panels=True,
    )


# -- the command -----------------------------------------------------------------------------


def find_viewer() -> str | None:
    """The ``rerun`` viewer next to this interpreter (the venv's bin), else on the PATH."""
    here = Path(sys.executable).parent / "rerun"
    if here.is_file() and os.access(here, os.X_OK):
        return os.fspath(here)
    return shutil.which("rerun")


def check_display() -> None:
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise BadInput(
            "no display to open the Rerun viewer on (DISPLAY and WAYLAND_DISPLAY are unset); "
            "write a recording instead with `--save FILE.rrd` and open it where there is a screen "
            "(`rerun FILE.rrd`), or run under Xvfb"
        )


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m tactile.episodes.viewer", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("paths", nargs="+", type=Path, help="run folder(s) or episode .mcap file(s); the 2nd and later are compared")
    p.add_argument("--epoch", type=int, help="episode of this evaluation epoch (default: the latest recorded)")
    p.add_argument("--episode", type=int, help="episode number within the epoch (default: the first)")
    p.add_argument("--save", type=Path, metavar="FILE.rrd", help="write a recording instead of opening the viewer")
    p.add_argument("--curves", action="store_true", help="learning curves only (metrics.jsonl), no episode")
    p.add_argument("--no-curves", action="store_true", help="leave the learning curves out of an episode recording")
    p.add_argument("--label", action="append", default=[], help="name of each run in the curves (default: config/object/seed)")
    p.add_argument("--force-full", type=float, default=5.0, help="N at which a region box is fully red (default 5)")
    p.add_argument("--arrow-m-per-n", type=float, default=0.01, help="force arrow length per N (default 0.01 m)")
    p.add_argument("--arrow-max", type=float, default=0.05, help="longest force arrow (default 0.05 m)")
    p.add_argument("--quiet", action="store_true")
    return p


def _write_rrd(parts: list[Path], target: Path) -> None:
    """Move the one recording to ``target``, or merge several into it with ``rerun rrd merge``
    (an .rrd file may hold several recordings; plain concatenation would break its footers)."""
    import subprocess

    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_name(target.name + ".tmp")
    if len(parts) == 1:
        shutil.copyfile(parts[0], tmp)
    else:
        cli = find_viewer()
        if cli is None:
            raise BadInput("the `rerun` CLI is not installed in this environment (needed to merge recordings); run `tactile setup`")
        res = subprocess.run([cli, "rrd", "merge", *map(os.fspath, parts), "-o", os.fspath(tmp)], capture_output=True, text=True, env=analytics_off_env())
        if res.returncode != 0:
            tmp.unlink(missing_ok=True)
            raise RuntimeError(f"rerun rrd merge failed: {res.stderr.strip()[-2000:]}")
    os.replace(tmp, target)


Target = tuple[Run, Path | None]
"""A command-line path as a run and its chosen episode file (``resolve``)."""
Recording = tuple[Any, Run | None, "Episode | None", Path | None]
"""One Rerun recording stream with the run, episode and episode file it shows (none for the curves)."""


def validate(args: argparse.Namespace) -> str | None:
    """The command line checked before anything is read: rerun-sdk installed, and either a viewer
    to spawn (its executable, returned) or a ``--save FILE.rrd``."""
    disable_analytics_here()
    if args.save is None:
        # Quieter viewer logs; and the SDK's warning about spawning a viewer while `CI` is set
        # (set here only to keep analytics off) would mislead.
        os.environ.setdefault("RUST_LOG", "warn,re_sdk::spawn=error")
    try:
        import rerun  # noqa: F401
    except ImportError as e:
        raise BadInput(
            f"rerun-sdk is not installed in {sys.prefix} ({e}); run `tactile setup` "
            f"(python_worker/requirements.txt pins rerun-sdk==0.41.0)"
        ) from e
    if args.save is None:
        check_display()
        viewer = find_viewer()
        if viewer is None:
            raise BadInput("the Rerun viewer (`rerun`) is not installed in this environment; run `tactile setup`, or use `--save FILE.rrd`")
        return viewer
    if args.save.suffix != ".rrd":
        raise BadInput(f"--save {args.save}: the file name must end in .rrd")
    return None


def open_recordings(args: argparse.Namespace, targets: list[Target], episodes: list[Episode | None]) -> list[Recording]:
    """One recording stream for the learning curves (``--curves``), else one per episode, named."""
    import rerun as rr

    recs: list[Recording] = []
    if args.curves:
        rec = rr.RecordingStream(APP_ID, send_properties=True)
        rec.send_recording_name("learning curves: " + ", ".join(r.name for r, _ in targets))
        recs.append((rec, None, None, None))
        return recs
    for (target_run, target_path), ep in zip(targets, episodes):
        rec = rr.RecordingStream(APP_ID, send_properties=True)
        meta = ep.metadata.get("tactile.run", {}) if ep else {}
        rec.send_recording_name(f"{target_run.name} epoch {meta.get('epoch', '?')} episode {meta.get('episode', '?')}")
        recs.append((rec, target_run, ep, target_path))
    return recs


def log_curves_recording(rec: Any, targets: list[Target], labels: list[str | None], quiet: bool) -> None:
    """Every run's learning curves into ``rec``."""
    n = 0
    for (r, _), lab in zip(targets, labels):
        n += len(log_curves(rec, r, lab))
    send_properties(rec, targets[0][0], None, None)
    if not quiet:
        print(f"learning curves of {len(targets)} run(s): {n} series", file=sys.stderr)


def log_episode_recording(rec: Any, shown: Recording, style: Style, args: argparse.Namespace, targets: list[Target], labels: list[str | None]) -> None:
    """One episode into ``rec``, with every compared run's curves unless ``--no-curves``."""
    _, run_, ep, ep_path = shown
    assert run_ is not None and ep is not None
    send_properties(rec, run_, ep, ep_path)
    logged = log_episode(rec, run_, ep, style)
    if not args.no_curves:
        # every compared run's curve goes into every episode recording
        for (r, _), lab in zip(targets, labels):
            log_curves(rec, r, lab)
    if not args.quiet:
        for w in logged.warnings:
            print(f"warning: {w}", file=sys.stderr)
        print(f"{ep_path}: {logged.steps} steps, {len(logged.entities)} entities", file=sys.stderr)


def save(streams: list[Path], args: argparse.Namespace) -> None:
    """The recordings' parts as one ``--save`` file."""
    _write_rrd(streams, args.save)
    if not args.quiet:
        print(f"wrote {args.save} (open it with `rerun {args.save}`)", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    """Validate the command line, read the runs and episodes, open one recording per episode (or
    one of the curves), log into each, and save them or show them in the spawned viewer."""
    viewer = validate(args)
    style = Style(force_full_n=args.force_full, arrow_m_per_n=args.arrow_m_per_n, arrow_max_m=args.arrow_max)
    targets = [resolve(p, args.epoch, args.episode, not args.curves) for p in args.paths]
    if args.curves and not any(r.root is not None and RunPaths(r.root).metrics.is_file() for r, _ in targets):
        raise BadInput("none of the runs has a metrics.jsonl yet (no epoch finished), so there are no learning curves")
    episodes = [load_episode(ep) if ep is not None else None for _, ep in targets]

    import rerun as rr

    labels = list(args.label) + [None] * len(targets)
    streams: list[Path] = []
    tmpdir = tempfile.TemporaryDirectory(prefix="tactile-view-") if args.save is not None else None
    try:
        if viewer is not None:
            # One viewer process for every recording (it keeps running after we exit; an
            # already running viewer on the port is reused).
            rr.init(APP_ID, spawn=False)  # module-level spawn needs an enabled global recording
            rr.spawn(connect=False, executable_path=viewer, hide_welcome_screen=True)
        recs = open_recordings(args, targets, episodes)
        for k, shown in enumerate(recs):
            rec, ep = shown[0], shown[2]
            bp = blueprint(args.curves, ep is not None, camera(ep), sensed_view_name(ep))
            if tmpdir is not None:
                part = Path(tmpdir.name) / f"part-{k}.rrd"
                rec.save(part, default_blueprint=bp)
                streams.append(part)
            else:
                rec.connect_grpc(default_blueprint=bp)
            if args.curves:
                log_curves_recording(rec, targets, labels, args.quiet)
            else:
                log_episode_recording(rec, shown, style, args, targets, labels)
            rec.flush(timeout_sec=VIEWER_FLUSH_TIMEOUT_S if args.save is None else 1e38)
        for rec, *_ in recs:
            rec.disconnect()
        if args.save is not None:
            save(streams, args)
    finally:
        if tmpdir is not None:
            tmpdir.cleanup()
    return core.EXIT_FINISHED


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return run(args)
    except BadInput as e:
        print(f"error: {e}", file=sys.stderr)
        return core.EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
