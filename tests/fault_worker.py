#!/usr/bin/env python3
"""A FAKE worker for testing the orchestrator's fault handling. It trains nothing.

It speaks the real worker protocol (JSON lines on stdout, exit codes 0/2/3), checkpoints and
resumes like the real worker, and computes a deterministic "score" from the spec, so a sweep
interrupted and resumed must end with exactly the results of an uninterrupted one. Faults are
chosen with the environment variable FAULTS, a comma-separated list of `fault:config_label`:

- `crash_once:L`  the first attempt of runs labelled L exits 1 at epoch 2 with a message on stderr
- `crash:L`       every attempt of L crashes
- `hang_once:L`   the first attempt of L goes silent at epoch 2 (until killed)
- `garbage:L`     L prints a line that is not protocol, then goes on
- `not_utf8:L`    L prints a line of bytes that are not UTF-8, then goes on
- `exit0:L`       L exits 0 at epoch 2 without writing a result
- `bad_input:L`   L reports bad input and exits 2
- `no_metrics:L`  L writes no `metrics.jsonl` even with METRICS=1 (its `result.json` has its score)
EPOCH_S (default 0.05) is the time per epoch. Every attempt appends `CUDA_VISIBLE_DEVICES` (or `-`)
and its start and end times to `gpu.log` in its run folder, so tests can see which GPU it was given. Every completed run appends one line to
`completions.log` in its run folder, so tests can count how often a run finished. With
METRICS=1 it also appends each epoch's line to `metrics.jsonl`, as the real worker does (the
curve rises from 0 to a level set by the configuration).

Checkpoints are laid out as the real worker's: `checkpoints/epoch-NNNNN.pt`, zip archives (as
`torch.save` writes them; here one JSON member), written atomically, the newest two kept, and a
damaged newest one falls back to the one before.
"""

import hashlib
import io
import json
import os
import signal
import sys
import time
import zipfile

stop = False


def on_term(signum, frame):
    global stop
    stop = True


def emit(event, **fields):
    sys.stdout.write(json.dumps({"v": 1, "event": event, **fields}) + "\n")
    sys.stdout.flush()


def atomic_write(path, text):
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def save_checkpoint(directory, state):
    """Write the checkpoint of ``state["epoch"]`` and keep the newest two; returns its name."""
    os.makedirs(directory, exist_ok=True)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_STORED) as z:
        z.writestr("fake/state.json", json.dumps(state))
    name = f"epoch-{state['epoch']:05d}.pt"
    tmp = os.path.join(directory, f".{name}.tmp-{os.getpid()}")
    with open(tmp, "wb") as f:
        f.write(buf.getvalue())
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, os.path.join(directory, name))
    for old in checkpoint_names(directory)[:-2]:
        os.unlink(os.path.join(directory, old))
    return name


def checkpoint_names(directory):
    if not os.path.isdir(directory):
        return []
    return sorted(n for n in os.listdir(directory) if n.startswith("epoch-") and n.endswith(".pt"))


def load_checkpoint(directory):
    """The newest readable checkpoint's state, or a fresh one."""
    for name in reversed(checkpoint_names(directory)):
        try:
            with zipfile.ZipFile(os.path.join(directory, name)) as z:
                return json.loads(z.read("fake/state.json"))
        except (OSError, ValueError, zipfile.BadZipFile, KeyError) as e:
            sys.stderr.write(f"warning: cannot read checkpoint {name}: {e}\n")
    return {"epoch": 0, "curve": []}


def main():
    signal.signal(signal.SIGTERM, on_term)
    signal.signal(signal.SIGINT, on_term)
    run_dir = sys.argv[sys.argv.index("--run-dir") + 1]
    try:
        spec = json.load(open(os.path.join(run_dir, "spec.json")))
    except (OSError, ValueError) as e:
        emit("error", message=f"cannot read spec.json: {e}", kind="bad_input")
        return 2
    label = spec["config"]["label"]
    faults = {}
    for item in filter(None, os.environ.get("FAULTS", "").split(",")):
        kind, _, target = item.partition(":")
        faults.setdefault(target, set()).add(kind)
    mine = faults.get(label, set())
    attempts_file = os.path.join(run_dir, "fault_attempts")
    attempt = int(open(attempts_file).read()) + 1 if os.path.exists(attempts_file) else 1
    atomic_write(attempts_file, str(attempt))

    if "bad_input" in mine:
        emit("error", message="spec.json: unknown task key `frobnicate`", kind="bad_input")
        return 2

    started_at = time.time()
    ckpt_dir = os.path.join(run_dir, "checkpoints")
    state = load_checkpoint(ckpt_dir)
    emit("started", run_id=spec["run_id"], resumed_from_epoch=state["epoch"], pid=os.getpid())
    epochs = spec["budget"]["epochs"]
    every = spec["budget"]["checkpoint_every"]
    base = int(hashlib.sha256(f"{spec['config']['id']}-{spec['seed']}".encode()).hexdigest()[:8], 16) / 2**32
    epoch_s = float(os.environ.get("EPOCH_S", "0.05"))

    while state["epoch"] < epochs:
        if stop:
            name = save_checkpoint(ckpt_dir, state)
            emit("checkpoint", epoch=state["epoch"], path=f"checkpoints/{name}")
            emit("error", message="interrupted", kind="interrupted")
            return 3
        e = state["epoch"] + 1
        if e == 2 and attempt == 1 and "crash_once" in mine or e == 2 and "crash" in mine:
            sys.stderr.write("Traceback (most recent call last):\nRuntimeError: simulated crash at epoch 2\n")
            return 1
        if e == 2 and "exit0" in mine:
            return 0
        if e == 2 and attempt == 1 and "hang_once" in mine:
            while True:
                time.sleep(1)
        if "garbage" in mine and e == 1:
            print("hello from a print() left in the worker", flush=True)
        if "not_utf8" in mine and e == 1:
            sys.stdout.flush()
            sys.stdout.buffer.write(b"\xff\xfe latin-1 caf\xe9 from a C library\n")
            sys.stdout.buffer.flush()
        time.sleep(epoch_s)
        cs = round(base * e, 6)
        state["epoch"] = e
        state["curve"].append(cs)
        emit("epoch", epoch=e, env_steps=e * 16, steps_per_s=1000.0, consecutive_successes=cs, episode_return=None)
        if os.environ.get("METRICS") == "1" and "no_metrics" not in mine:
            with open(os.path.join(run_dir, "metrics.jsonl"), "a") as f:
                f.write(json.dumps({"epoch": e, "env_steps": e * 16, "consecutive_successes": cs}) + "\n")
        if e % every == 0 or e == epochs:
            name = save_checkpoint(ckpt_dir, state)
            emit("checkpoint", epoch=e, path=f"checkpoints/{name}")

    # The core's default score (`tail`): the mean over the last quarter of the epochs.
    tail = state["curve"][-max(1, int(len(state["curve"]) * 0.25 + 0.5)) :]
    score = sum(tail) / len(tail)
    result = {
        "schema_version": 1,
        "run_id": spec["run_id"],
        "config": spec["config"],
        "object": spec["object"]["name"],
        "seed": spec["seed"],
        "epochs": epochs,
        "env_steps": epochs * 16,
        "wall_s": 0.0,
        "score": score,
        "score_kind": "tail",
        "smoothing_window": 50,
        "final_consecutive_successes": state["curve"][-1],
        "smoothed_final": state["curve"][-1],
        "auc_per_epoch": score,
        "scene_hash": "fake",
        "versions": {"tactile": "fake", "mujoco": "", "torch": "", "learner": "", "python": ""},
    }
    atomic_write(os.path.join(run_dir, "result.json"), json.dumps(result))
    with open(os.path.join(run_dir, "gpu.log"), "a") as f:
        f.write(f"{os.environ.get('CUDA_VISIBLE_DEVICES', '-')} {started_at} {time.time()}\n")
    with open(os.path.join(run_dir, "completions.log"), "a") as f:
        f.write("finished\n")
    emit("finished", score=score, epochs=epochs)
    return 0


if __name__ == "__main__":
    sys.exit(main())
