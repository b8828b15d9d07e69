#!/usr/bin/env bash
# The Python package: `pip install .` (one release build of the abi3 wheel through maturin) in a
# venv made here, with the test and optuna extras, then its pytest suite. MAZERL_REQUIRE_GPU=1
# makes the GPU tests mandatory; MAZERL_REQUIRE_OPTUNA=1 makes a missing Optuna a failure of
# test_optimize.py instead of a skip.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV="${MAZERL_PY_VENV:-target/py-venv}"
rm -rf "$VENV"
python3 -m venv "$VENV"
"$VENV/bin/pip" install --quiet --upgrade pip
# The optuna extra (mazerl.optimize's tests, about 5 s): 13 s more of downloads and installs on a
# loaded 2-core machine without a pip cache.
"$VENV/bin/pip" install --quiet ".[test,optuna]"
# Run from outside the checkout so the installed package (not python/mazerl) is what is tested.
cd python/tests
MAZERL_REQUIRE_OPTUNA=1 "../../$VENV/bin/python" -m pytest -q -p no:cacheprovider .
