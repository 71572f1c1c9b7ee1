#!/usr/bin/env bash
# Every test of the project: Rust unit and integration tests, the Python package's lint and type
# checks, then the Python worker's tests. It sets up the worker environment first (created on first
# use, reused afterwards), so the integration tests run the real worker, and asks them to fail
# rather than skip without it. With CI set (as .ci/run sets it), a skipped test fails too.
# First the checks that keep the Rust code in order: its layout (rustfmt.toml), clippy's lints and
# the API docs, every warning an error.
set -euo pipefail
cd "$(dirname "$0")/.."

cargo fmt --check
cargo clippy --locked --workspace --all-targets -- -D warnings
RUSTDOCFLAGS="-D warnings" cargo doc --locked --workspace --no-deps
cargo build --locked
cargo run --locked --quiet -- setup
export TACTILE_REQUIRE_WORKER=1
cargo test --locked
py=.tactile/venv/bin/python
(cd python_worker && "../$py" -m ruff check . && "../$py" -m mypy && "../$py" -m mypy.stubtest tactile._core)
"$py" -m pytest python_worker/tests -q -p no:cacheprovider
