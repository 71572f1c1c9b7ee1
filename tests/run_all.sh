#!/usr/bin/env bash
# Every test of the project: Rust unit and integration tests, then the Python worker's tests.
# It sets up the worker environment first (created on first use, reused afterwards), so the
# integration tests run the real worker, and asks them to fail rather than skip without it.
set -euo pipefail
cd "$(dirname "$0")/.."

cargo build --locked
cargo run --locked --quiet -- setup
export TACTILE_REQUIRE_WORKER=1
cargo test --locked
.tactile/venv/bin/python -m pytest python_worker/tests -q -p no:cacheprovider
