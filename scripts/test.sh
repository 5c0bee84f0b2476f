#!/usr/bin/env bash
# The test command of the README: installs what the tests need, starts the local llama.cpp
# server for the real-server test, runs the Rust tests, stops the server; then builds the
# Python wheel as `pip install ./python` does, installs it into a fresh virtualenv and runs
# its pytest suite (python/tests).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh --test
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}"
chmod 700 "$XDG_RUNTIME_DIR"
log=$(mktemp)
python3 crates/agent/tests/llama_server.py > "$log" 2>&1 &
server=$!
trap 'kill $server 2>/dev/null || true' EXIT
for _ in $(seq 1 240); do
  if grep -q '^READY ' "$log"; then break; fi
  if ! kill -0 $server 2>/dev/null; then cat "$log" >&2; echo "the llama.cpp test server did not start" >&2; exit 1; fi
  sleep 0.5
done
url=$(grep '^READY ' "$log" | head -n1 | cut -d' ' -f2)
if [ -z "$url" ]; then cat "$log" >&2; echo "the llama.cpp test server did not become ready" >&2; exit 1; fi
export PANONAV_TEST_LLM_URL="$url"
# the scene loader's mutation fuzzer (crates/sim/tests/fuzz_loader.rs) runs this long
export PANONAV_FUZZ_SECS="${PANONAV_FUZZ_SECS:-120}"
echo "llama.cpp test server at $url" >&2
cargo test "$@"
kill $server 2>/dev/null || true

# the wheel (pyo3, abi3): built by maturin from PyPI in pip's isolated build environment, as a
# user's `pip install ./python` builds it (the Cargo profile `wheel` of python/pyproject.toml:
# release, no debug info); then a fresh venv with the test packages. (Building it with the tests'
# dev profile does not reuse their crates: `-p panonav-python` resolves other features than the
# workspace's tests with their dev-dependencies, and it took longer than the release build.)
PY=${PYTHON:-python3}
venv=$(mktemp -d)/venv
wheels=$(mktemp -d)
$PY -m venv "$venv"
"$venv/bin/python" -m pip install -q --upgrade pip
"$venv/bin/python" -m pip wheel -q --no-deps -w "$wheels" ./python
# ray: the Ray example (python/examples/ray_eval.py) is tested on a local Ray instance
"$venv/bin/python" -m pip install -q "$wheels"/panonav-*.whl numpy pytest mcap mcap-protobuf-support ray
if [ -z "${PANONAV_BIN:-}" ] && [ -x target/debug/panonav ]; then export PANONAV_BIN="$PWD/target/debug/panonav"; fi
# from the repository root, so that python/panonav (the sources, without the native module)
# does not shadow the installed package
"$venv/bin/python" -m pytest python/tests -q -p no:cacheprovider
