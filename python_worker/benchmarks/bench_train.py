"""Training throughput against env-only throughput, measured in the same run.

Runs the real worker loop (``tactile.learn.trainer.Trainer``: rl_games rollout + PPO updates, metrics,
no checkpoints until the end, no evaluation) in a temporary run folder, once per network size,
and reads the per-epoch timings it writes to ``metrics.jsonl``:

- training throughput = env steps / epoch wall time (env, policy inference and learning);
- env-only throughput = env steps / time spent inside ``BatchEnv.step`` in the same epochs;
- learner share = 1 - env time / epoch time (inference, GAE, PPO updates, bookkeeping).

The first ``--warmup`` epochs are excluded. One torch thread. Usage::

    nice python benchmarks/bench_train.py                      # real env, CPU default and study sizes
    python benchmarks/bench_train.py --env dummy --epochs 4    # the learner alone (dummy env)
    python benchmarks/bench_train.py --sizes 256x256 --num-envs 64 --json
"""

from __future__ import annotations

import argparse
import io
import json
import sys
import tempfile
from pathlib import Path
from typing import Any

import torch


def make_spec(num_envs: int, horizon: int, epochs: int, dense: int, lstm: int, seed: int) -> dict[str, Any]:
    from tactile.shared import core

    regions = ["FFdis", "MFdis", "RFdis", "LFdis", "THdis"]
    o = core.object_kind("tennis")
    return {
        "schema_version": 1,
        "run_id": f"bench-{dense}x{lstm}",
        "sweep": "bench",
        "config": {"id": core.config_id(regions), "label": "fingertips", "regions": regions},
        "tactile_slots": 5,
        "object": {"name": o.name, "shape": o.shape, "size": list(o.size), "mass": o.mass, "shell": o.shell,
                   "friction": o.friction, "com_offset": [0.0, 0.0, 0.0]},
        "seed": seed,
        "budget": {"epochs": epochs, "num_envs": num_envs, "horizon": horizon, "checkpoint_every": 0,
                   "eval_every": 0, "eval_episodes": 0},
        "task": {},
        "learner": {"dense_units": dense, "lstm_units": lstm},
    }


def env_factory(kind: str) -> Any:
    if kind == "real":
        from tactile.sim.env import make_batch_env

        return make_batch_env
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from dummy_env import make_dummy_batch_env

    return make_dummy_batch_env


def measure(kind: str, num_envs: int, horizon: int, epochs: int, warmup: int, dense: int, lstm: int, seed: int) -> dict[str, Any]:
    from tactile.learn.learner import LearnerConfig
    from tactile.learn.trainer import Trainer
    from tactile.shared.protocol_io import Protocol
    from tactile.shared.runfolder import RunPaths

    spec = make_spec(num_envs, horizon, epochs, dense, lstm, seed)
    with tempfile.TemporaryDirectory(prefix="bench-train-") as d:
        paths = RunPaths(Path(d))
        paths.spec.write_text(json.dumps(spec))
        cfg = LearnerConfig.from_overrides(spec["learner"])
        code = Trainer(spec, cfg, paths, Protocol(io.StringIO()), env_factory(kind)).run()
        if code != 0:
            raise SystemExit(f"training failed with exit code {code}")
        rows = [json.loads(line) for line in paths.metrics.read_text().splitlines()][warmup:]
    steps = num_envs * horizon * len(rows)
    epoch_t = sum(r["epoch_time_s"] for r in rows)
    env_t = sum(r["env_time_s"] for r in rows)
    update_t = sum(r["update_time_s"] for r in rows)
    return {
        "env": kind,
        "network": f"dense {dense} / lstm {lstm}",
        "num_envs": num_envs,
        "horizon": horizon,
        "epochs_measured": len(rows),
        "env_steps": steps,
        "train_steps_per_s": steps / epoch_t,
        "env_only_steps_per_s": steps / env_t,
        "ratio": env_t / epoch_t,
        "learner_share": 1.0 - env_t / epoch_t,
        "update_share": update_t / epoch_t,
    }


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", choices=["real", "dummy"], default="real")
    p.add_argument("--num-envs", type=int, default=64)
    p.add_argument("--horizon", type=int, default=16)
    p.add_argument("--epochs", type=int, default=5, help="epochs per size, warm-up included")
    p.add_argument("--warmup", type=int, default=1)
    p.add_argument("--sizes", default="256x256,1024x512", help="DENSExLSTM,... (CPU default, study)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true", help="one JSON object per size instead of the table")
    a = p.parse_args()
    torch.set_num_threads(1)
    results = []
    for size in a.sizes.split(","):
        dense, lstm = (int(x) for x in size.lower().split("x"))
        r = measure(a.env, a.num_envs, a.horizon, a.epochs, a.warmup, dense, lstm, a.seed)
        results.append(r)
        if a.json:
            print(json.dumps(r))
    if not a.json:
        print(f"{'network':<22} {'envs':>5} {'steps':>7} {'train st/s':>11} {'env-only st/s':>14} {'train/env':>10} {'learner share':>14}")
        for r in results:
            print(f"{r['network']:<22} {r['num_envs']:>5} {r['env_steps']:>7} {r['train_steps_per_s']:>11.0f} "
                  f"{r['env_only_steps_per_s']:>14.0f} {r['ratio']:>10.2f} {r['learner_share']:>14.0%}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
