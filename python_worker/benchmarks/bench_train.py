"""Training throughput against env-only throughput, in the same epochs (run by ``tactile bench train``).

Runs the real worker loop (``tactile.learn.trainer.Trainer``: rl_games rollout and PPO updates,
metrics; no checkpoints until the end, no evaluation) in a temporary run folder, once per
network size, with one torch thread, and reads the per-epoch timings it writes to
``metrics.jsonl`` (the first ``--warmup`` epochs left out):

- training throughput: env steps / epoch wall time (env, policy inference and learning);
- env-only throughput: env steps / time spent inside ``BatchEnv.step`` in the same epochs;
- learner share: 1 - env time / epoch time (inference, GAE, PPO updates, bookkeeping).

Sizes: the CPU default network (dense 256, LSTM 256) and the study's (dense 1024, LSTM 512).
Prints one JSON object (see docs/benchmarks.md)::

    python benchmarks/bench_train.py [--num-envs 64] [--horizon 16] [--epochs 5] [--quick]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import sys
import tempfile
from pathlib import Path
from typing import Any

import torch

from common import emit, log

SIZES = {"cpu_default": (256, 256), "study": (1024, 512)}
"""The networks measured: name -> (dense units, LSTM units)."""


def make_spec(num_envs: int, horizon: int, epochs: int, dense: int, lstm: int, seed: int, task: dict[str, Any] | None = None) -> dict[str, Any]:
    """The spec of a fingertips run of the tennis ball, built by the Rust core as `tactile run` builds one."""
    from tactile import _core

    request = {
        "sweep": "bench",
        "regions": ["fingertips"],
        "tactile_slots": 5,
        "object": {"name": "tennis"},
        "seed": seed,
        "budget": {"epochs": epochs, "num_envs": num_envs, "horizon": horizon, "checkpoint_every": 0, "eval_every": 0, "eval_episodes": 0},
        "task": dict(task or {}),
        "learner": {"dense_units": dense, "lstm_units": lstm},
    }
    spec: dict[str, Any] = json.loads(_core.build_spec_json(json.dumps(request)))
    return spec


def measure(num_envs: int, horizon: int, epochs: int, warmup: int, dense: int, lstm: int, seed: int, task: dict[str, Any] | None = None) -> dict[str, Any]:
    """Train one run of the network ``dense`` x ``lstm`` (task settings ``task`` over the defaults)
    and summarise its epochs' timings."""
    from tactile.learn.inputs import read_spec
    from tactile.learn.trainer import Trainer
    from tactile.shared.protocol_io import Protocol
    from tactile.shared.runfolder import RunPaths
    from tactile.sim.factory import make_batch_env

    with tempfile.TemporaryDirectory(prefix="bench-train-") as d:
        paths = RunPaths(Path(d))
        paths.spec.write_text(json.dumps(make_spec(num_envs, horizon, epochs, dense, lstm, seed, task)))
        code = Trainer(read_spec(paths), paths, Protocol(io.StringIO()), make_batch_env).run()
        if code != 0:
            raise SystemExit(f"training failed with exit code {code}")
        rows = [json.loads(line) for line in paths.metrics.read_text().splitlines()][warmup:]
    steps = num_envs * horizon * len(rows)
    epoch_t = sum(r["epoch_time_s"] for r in rows)
    env_t = sum(r["env_time_s"] for r in rows)
    update_t = sum(r["update_time_s"] for r in rows)
    return {
        "dense_units": dense,
        "lstm_units": lstm,
        "epochs_measured": len(rows),
        "env_steps": steps,
        "train_steps_per_s": round(steps / epoch_t, 1),
        "env_only_steps_per_s": round(steps / env_t, 1),
        "ratio_to_env_only": round(env_t / epoch_t, 3),
        "learner_share": round(1.0 - env_t / epoch_t, 3),
        "update_share": round(update_t / epoch_t, 3),
    }


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--num-envs", type=int, default=64)
    p.add_argument("--horizon", type=int, default=16)
    p.add_argument("--epochs", type=int, default=5, help="epochs per size, warm-up included")
    p.add_argument("--warmup", type=int, default=1)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--quick", action="store_true", help="tiny sizes (a check that it runs, not a measurement)")
    a = p.parse_args()
    if a.quick:
        a.num_envs, a.horizon, a.epochs, a.warmup = 4, 4, 2, 1
    torch.set_num_threads(1)
    figures: dict[str, Any] = {"num_envs": a.num_envs, "horizon": a.horizon, "torch_threads": torch.get_num_threads()}
    for name, (dense, lstm) in SIZES.items():
        log(f"train: {name} network (dense {dense}, LSTM {lstm}), {a.num_envs} envs x {a.horizon} steps x {a.epochs} epochs")
        # The learner library prints; stdout carries only the figures.
        with contextlib.redirect_stdout(sys.stderr):
            figures[name] = measure(a.num_envs, a.horizon, a.epochs, a.warmup, dense, lstm, a.seed)
    emit(figures)
    return 0


if __name__ == "__main__":
    sys.exit(main())
