#!/usr/bin/env bash
# Optional CI step: the official-weights importer is numerically equivalent to Keras.
#
# Creates a separate venv (default .venv-tf; KERAS_VENV=path to choose another) with tensorflow-cpu +
# tf-keras — never in the product venv: TF must not touch its protobuf 4.25.9 pin — installs the
# project there with --no-deps plus the few runtime packages the importer modules import, then runs
# tests/importers/test_keras_equivalence.py (official JSON graph → random weights → .h5 →
# import → max |ONNX − Keras| < 1e-4). Exits non-zero on failure. A venv installed by an earlier run
# (stamp file) is reused.
set -euo pipefail
cd "$(dirname "$0")/.."
start=$(date +%s)
VENV="${KERAS_VENV:-.venv-tf}"
PY="${PYTHON:-python3}"
REQS="tensorflow-cpu tf-keras h5py>=3.8 onnxruntime pytest numpy onnx==1.22.0 protobuf==4.25.9 typer pydantic"
STAMP="$VENV/.keras-check-stamp"
if [ ! -f "$STAMP" ] || [ "$(cat "$STAMP")" != "$REQS | $(pwd)" ]; then
  [ -x "$VENV/bin/python" ] || "$PY" -m venv "$VENV"
  # shellcheck disable=SC2086
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check --no-compile $REQS 2>&1 \
    | grep -v "^WARNING: Location" || true
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check --no-compile --no-deps -e . 2>&1 \
    | grep -v "^WARNING: Location" || true
  echo "$REQS | $(pwd)" > "$STAMP"
fi
if ! "$VENV/bin/python" -c "import tensorflow, tf_keras, app.importers.convert" >/dev/null 2>&1; then
  rm -f "$STAMP"
  echo "keras_check: the venv $VENV is not usable (tensorflow / tf_keras / the project do not import)" >&2
  exit 1
fi
installed=$(date +%s)
report="$(mktemp)"
export KERAS_CHECK_REPORT="$report" TF_CPP_MIN_LOG_LEVEL=2 CUDA_VISIBLE_DEVICES=""
# --noconftest: tests/conftest.py imports the product's full dependency set (cv2 …), not needed here
set +e
"$VENV/bin/python" -m pytest tests/importers/test_keras_equivalence.py -q -rs -p no:cacheprovider --noconftest
rc=$?
set -e
end=$(date +%s)
[ -s "$report" ] && cat "$report"
rm -f "$report"
echo "keras_check: install $((installed - start)) s, tests $((end - installed)) s, total $((end - start)) s (rc=$rc)"
# rc 5 = nothing collected/ran (e.g. ../shared absent): a clean skip, not a failure
if [ "$rc" -eq 5 ]; then exit 0; fi
exit "$rc"
