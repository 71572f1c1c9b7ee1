#!/usr/bin/env bash
# Benchmark of the orchestrator itself, in one invocation:
#  1. overhead: a sweep of many very short runs with the fake worker (tests/fault_worker.py):
#     the orchestrator's own CPU time per run and the time from a worker's exit to the next start;
#  2. scaling: the same sweep of real tiny training runs on 1 worker and on all cores, and the
#     speed-up (goal: at least 0.95 x cores). Noisy on shared machines: run it on a quiet one.
# Usage: orchestrator/benches/sweep_overhead.sh [RUNS] [REAL_RUNS]
set -euo pipefail
cd "$(dirname "$0")/../.."
runs=${1:-200}
real_runs=${2:-4}
cores=$(nproc)
cargo build --release --locked --quiet
bin=target/release/tactile
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

seeds=$(python3 -c "print(list(range($runs)))")
cat > "$work/many.toml" <<PLAN
[sweep]
name = "many"
results_dir = "$work/results"
seeds = $seeds
[budget]
epochs = 1
num_envs = 1
checkpoint_every = 1
[[object]]
name = "tennis"
[[config]]
regions = ["THdis"]
PLAN
echo "== overhead: $runs runs of the fake worker (1 epoch each), $cores workers"
start=$(date +%s.%N)
TACTILE_WORKER="python3 tests/fault_worker.py" EPOCH_S=0 "$bin" run "$work/many.toml" --jobs "$cores" 2> "$work/many.log" > /dev/null
end=$(date +%s.%N)
grep '^overhead:' "$work/many.log"
python3 - "$start" "$end" "$runs" <<'PY'
import sys
start, end, runs = float(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3])
print(f"wall {end - start:.2f} s for {runs} runs ({(end - start) / runs * 1e3:.1f} ms per run, python start-up included)")
PY

echo "== scaling: $real_runs real tiny training runs, 1 worker vs $cores"
"$bin" setup 2>/dev/null
cat > "$work/real.toml" <<PLAN
[sweep]
name = "real"
results_dir = "RESULTS"
seeds = $(python3 -c "print(list(range($real_runs)))")
[budget]
epochs = 8
num_envs = 8
horizon = 16
checkpoint_every = 8
[learner]
dense_units = 64
lstm_units = 64
[[object]]
name = "tennis"
[[config]]
regions = ["fingertips"]
PLAN
declare -A wall
for jobs in 1 "$cores"; do
  sed "s#RESULTS#$work/real-$jobs#" "$work/real.toml" > "$work/real-$jobs.toml"
  s=$(date +%s.%N)
  "$bin" run "$work/real-$jobs.toml" --jobs "$jobs" > /dev/null 2> "$work/real-$jobs.log" || { cat "$work/real-$jobs.log"; exit 1; }
  e=$(date +%s.%N)
  wall[$jobs]=$(python3 -c "print($e - $s)")
  echo "jobs $jobs: wall ${wall[$jobs]} s"
done
python3 - "${wall[1]}" "${wall[$cores]}" "$cores" <<'PY'
import sys
one, many, cores = float(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3])
speedup = one / many
print(f"speed-up {speedup:.2f}x on {cores} cores = {speedup / cores:.2f} x cores (goal >= 0.95)")
PY
