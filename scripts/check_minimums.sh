#!/usr/bin/env bash
# The declared minimum versions, checked: a fresh venv with torch (TORCH as for setup), then the
# package with every direct dependency at the lowest version pyproject.toml allows (uv's
# --resolution lowest-direct), then the fast tests. `make test-minimums`; not part of `make test`
# (it downloads the old releases). torch itself stays the build install_torch.sh gives.
set -euo pipefail
cd "$(dirname "$0")/.."
work=$(mktemp -d "${TMPDIR:-/tmp}/simscenes-minimums.XXXXXX")
trap 'rm -rf "$work"' EXIT
python3 -m venv "$work/venv"
bash scripts/install_torch.sh "$work/venv"
"$work/venv/bin/pip" --disable-pip-version-check -q install uv
"$work/venv/bin/uv" pip install -q --python "$work/venv/bin/python" --resolution lowest-direct -e ".[test]"
"$work/venv/bin/uv" pip list --python "$work/venv/bin/python" 2>/dev/null |
  grep -iE '^(numpy|scipy|torch|mitsuba|drjit|arcade-pyrender|trimesh|openexr|opencv-python-headless|pyyaml|pydantic|tqdm|matplotlib|typer|poselib|pycolmap) '
"$work/venv/bin/python" -m pytest -q -p no:cacheprovider -m "not slow and not ray and not sweep" tests
