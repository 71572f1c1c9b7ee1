"""``python -m tactile gpu-check``: the bounded GPU check, run on Warp's CPU device with small
settings (every part runs and finishes within the check's minutes), and its limits (a part that
runs out is recorded as ``timed_out`` and the later parts still run)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tactile.gpu.check import LIMITS_ENV, PARTS, figures_problem, largest_difference, part_limit, part_limits_from_env

MINUTES = 4.0
"""The CPU check's limit. With the small settings below on two busy cores the parts before training
took about 90 s (doctor 6, parity 20, bench 23, resume 37 to 57) and the training part the rest, less
its SIGTERM grace: the check ended after 211 to 218 s."""
SMALL = [
    "--device", "cpu", "--worlds", "16",
    "--parity-k", "not training_on_the_device",  # the resume part trains on the device instead
    "--bench-args", "--steps 2 --warmup 1 --repeats 1 --train-epochs 2 --horizon 4 --cpu-envs 4",
    "--train-envs", "4", "--train-horizon", "4", "--control-steps", "30",
    "--task-json", '{"goal_timeout_s": 1.0}',  # episodes end within the controls' 30 steps
]  # fmt: skip


def gpu_check(out: Path, args: list[str], limit_s: float, env: dict[str, str] | None = None) -> tuple[subprocess.CompletedProcess[str], float]:
    t0 = time.monotonic()
    proc = subprocess.run([sys.executable, "-m", "tactile", "gpu-check", "--out", str(out), *args], capture_output=True, text=True, timeout=limit_s, env=env)
    return proc, time.monotonic() - t0


def test_the_check_runs_every_part_on_the_warp_cpu_device_within_its_minutes(tmp_path: Path) -> None:
    pytest.importorskip("mujoco_warp", reason="MuJoCo Warp is installed by `tactile setup` (requirements.txt)")
    proc, wall = gpu_check(tmp_path, ["--minutes", str(MINUTES), *SMALL], 60 * MINUTES + 60)
    assert wall < 60 * MINUTES + 15, f"the check took {wall:.0f} s"  # the interpreter's start-up beside the limit
    printed = json.loads(proc.stdout.strip().splitlines()[-1])
    report = json.loads((tmp_path / "gpu-check.json").read_text())
    assert printed == report
    parts = report["parts"]
    assert list(parts) == list(PARTS)
    assert all(p["status"] == "ok" for p in parts.values()), {k: (p["status"], p.get("tail")) for k, p in parts.items()}
    assert proc.returncode == 0 and report["status"] == "ok"
    assert all(isinstance(p["seconds"], float) and p["seconds"] <= p["limit_s"] for p in parts.values())

    doctor = parts["doctor"]["figures"]
    assert "cpu" in doctor["gpu_info"]["warp"]["kernels"] and doctor["packages"]["mujoco-warp"] == doctor["versions"]["mujoco-warp"]
    parity = parts["parity"]["figures"]
    assert parity["tests"] > 10 and parity["passed"] == parity["tests"] - parity["skipped"] and parity["failed"] == 0
    bench = parts["bench"]["figures"]
    assert bench["warp_rows"][0]["worlds"] == 16 and bench["warp_rows"][0]["env_steps_per_s"]["median"] > 0 and bench["train"]["ratio_to_cpu"] > 0
    resume = parts["resume"]["figures"]
    assert isinstance(resume["max_abs_diff"], float) and resume["resumed_from_epoch"] == resume["interrupt_after"]
    assert resume["max_abs_diff"] == 0.0  # Warp's CPU device resumes exactly
    train = parts["train"]["figures"]
    assert train["epochs"] >= 1 and len(train["curve"]) == train["epochs"] and train["stopped"] == "sigterm"
    for name in ("zero_action", "exploration"):
        assert isinstance(train["controls"][name]["successes_per_episode"], float), train["controls"]
    log = (tmp_path / "gpu-check.log").read_text()
    assert all(f"{p}| $ " in log for p in PARTS)


def test_a_part_past_its_limit_is_timed_out_and_the_later_parts_still_run(tmp_path: Path) -> None:
    tests, benchmarks = tmp_path / "tests", tmp_path / "benchmarks"
    tests.mkdir()
    benchmarks.mkdir()
    (tests / "test_warp.py").write_text("import time\n\ndef test_fast():\n    pass\n\ndef test_slow():\n    time.sleep(120)\n")
    (benchmarks / "bench_warp.py").write_text('import json, sys\nprint("measuring", file=sys.stderr)\nprint(json.dumps({"argv": sys.argv[1:]}))\n')
    out = tmp_path / "out"
    env = {**os.environ, LIMITS_ENV: "parity=6"}
    args = ["--minutes", "1", "--device", "cpu", "--parts", "parity,bench", "--tests", str(tests), "--benchmarks", str(benchmarks)]
    proc, wall = gpu_check(out, args, 90, env)
    assert wall < 60
    report = json.loads((out / "gpu-check.json").read_text())
    assert proc.returncode == 1 and report["status"] == "failed" and list(report["parts"]) == ["parity", "bench"]
    parity, bench = report["parts"]["parity"], report["parts"]["bench"]
    assert parity["status"] == "timed_out" and parity["limit_s"] == 6.0 and parity["returncode"] is None
    assert parity["figures"]["partial"] and parity["figures"]["passed"] == 1 and parity["tail"].strip() == "."  # what pytest had printed
    assert bench["status"] == "ok" and bench["figures"] == {"argv": ["--device", "cpu", "--worlds", "16"]}
    log = (out / "gpu-check.log").read_text()
    assert "parity| ran past its limit" in log and "bench!| measuring" in log


def test_each_part_gets_its_share_of_the_time_left_and_the_last_all_of_it() -> None:
    assert part_limit("train", 100.0, ["train"], {}) == 100.0
    assert part_limit("resume", 110.0, ["resume", "train"], {}) == pytest.approx(50.0)
    assert part_limit("parity", 100.0, list(PARTS)[1:], {"parity": 5.0}) == 5.0
    assert part_limits_from_env("parity=5, bench=7.5") == {"parity": 5.0, "bench": 7.5}
    with pytest.raises(ValueError, match="part=seconds"):
        part_limits_from_env("physics=5")


def test_the_resume_difference_is_the_largest_over_every_metric_and_epoch() -> None:
    a = [{"epoch": 1, "loss": 1.0, "wall_s": 3.0, "drop_rate": None}, {"epoch": 2, "loss": 2.0, "wall_s": 5.0, "drop_rate": 0.5}]
    b = [{"epoch": 1, "loss": 1.0, "wall_s": 9.0, "drop_rate": None}, {"epoch": 2, "loss": 2.25, "wall_s": 1.0, "drop_rate": 0.5}]
    d = largest_difference(a, b)
    assert d["max_abs_diff"] == 0.25 and d["worst"] == {"epoch": 2, "key": "loss", "a": 2.0, "b": 2.25}
    assert d["per_epoch"] == [0.0, 0.25] and not d["identical"]
    assert largest_difference(a, a)["identical"]


def test_a_doctor_on_cuda_without_a_gpu_fails_and_parity_needs_a_passed_test() -> None:
    no_gpu = {"gpu_info": {"torch": {"cuda_available": False}, "warp": {"kernels": {"cpu": "ok (0.0 s)"}}}}
    assert figures_problem("doctor", no_gpu, "cuda") == "torch sees no CUDA device"
    assert figures_problem("doctor", no_gpu, "cpu") is None
    gpu = {"gpu_info": {"torch": {"cuda_available": True}, "warp": {"kernels": {"cpu": "ok (0.0 s)", "cuda:0": "ok (1.2 s)"}}}}
    assert figures_problem("doctor", gpu, "cuda") is None
    assert figures_problem("parity", {"tests": 3, "passed": 0, "skipped": 3}, "cuda") == "no parity test passed"


def test_a_stopped_check_kills_its_running_part_and_writes_the_json(tmp_path: Path) -> None:
    tests = tmp_path / "tests"
    tests.mkdir()
    pid_file = tmp_path / "pytest.pid"
    (tests / "test_warp.py").write_text(
        f"import os, pathlib, time\n\ndef test_slow():\n    pathlib.Path({str(pid_file)!r}).write_text(str(os.getpid()))\n    time.sleep(120)\n"
    )
    out = tmp_path / "out"
    args = ["--out", str(out), "--minutes", "2", "--device", "cpu", "--parts", "parity,bench", "--tests", str(tests)]
    cmd = [sys.executable, "-m", "tactile", "gpu-check", *args]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not pid_file.exists() and time.monotonic() < deadline:
        time.sleep(0.2)
    assert pid_file.exists(), "the parity part did not start its test"
    proc.send_signal(signal.SIGTERM)
    stdout, _ = proc.communicate(timeout=30)
    assert proc.returncode == 128 + signal.SIGTERM
    report = json.loads((out / "gpu-check.json").read_text())
    assert json.loads(stdout.strip().splitlines()[-1]) == report
    assert report["status"] == "interrupted" and report["parts"]["parity"]["status"] == "interrupted" and report["parts"]["bench"]["status"] == "pending"
    status = Path(f"/proc/{pid_file.read_text()}/status")
    time.sleep(0.5)
    assert not status.exists() or "zombie" in status.read_text(), "the part's test process outlived the check"
