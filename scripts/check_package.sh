#!/usr/bin/env bash
# The package as a user installs it: build the wheel (it must hold every module of the checkout),
# install it into a fresh venv outside the checkout (torch first, then the wheel in one plain
# `pip install` with nothing fixed up after it, and `pip check`), and run there (the checkout is never on
# sys.path): the CLI, a tiny generate + verify,
# a few steps of the frozen-encoder preset (the encoder read from the installed package), evaluate,
# and examples/test_opencv_pnp.py through the installed pytest plugin; `view` without the optional
# rerun extra is a one-line error. Run by `make test`.
set -euo pipefail
cd "$(dirname "$0")/.."
REPO=$(pwd)
VENV=${VENV:-.venv}
work=$(mktemp -d "${TMPDIR:-/tmp}/simscenes-package.XXXXXX")
trap 'rm -rf "$work"' EXIT
PIP="$work/venv/bin/pip --disable-pip-version-check -q"

"$VENV/bin/pip" wheel -q --no-deps --no-build-isolation -w "$work/dist" . >/dev/null
rm -rf build simscenes.egg-info
wheel=$(ls "$work"/dist/simscenes-*.whl)
echo "package: $(basename "$wheel"), $(du -k "$wheel" | cut -f1) KB"
python3 - "$REPO" "$wheel" <<'EOF'
import pathlib, sys, zipfile
repo, wheel = pathlib.Path(sys.argv[1]), sys.argv[2]
have = set(zipfile.ZipFile(wheel).namelist())
# the testbed at the top level, the method's folder train/ as the package simscenes_train
want = {p.relative_to(repo).as_posix() for p in (repo / "simscenes").rglob("*.py")}
want |= {"simscenes_train/" + p.relative_to(repo / "train").as_posix() for p in (repo / "train").rglob("*.py")}
missing = sorted(want - have)
assert not missing, f"the wheel lacks modules of the checkout: {missing}"
print(f"wheel holds all {len(want)} modules of the checkout")
EOF
python3 -m venv "$work/venv"
bash "$REPO/scripts/install_torch.sh" "$work/venv"  # torch first, as README says, then one plain pip install
$PIP install "$wheel" pytest
"$work/venv/bin/pip" --disable-pip-version-check check

cd "$work"  # outside the checkout: only the installed package can be imported
S="$work/venv/bin/simscenes"
"$work/venv/bin/python" - "$REPO" <<'EOF'
import sys, simscenes, simscenes_train
for m in (simscenes, simscenes_train):
    assert not m.__file__.startswith(sys.argv[1]), f"{m.__name__} imported from the checkout: {m.__file__}"
EOF
"$S" --help >/dev/null
"$S" generate tiny --out ds --quiet
"$S" verify ds
"$S" train cpu-frozen --data ds --out run --quiet --set steps=4 --set image_height=32 \
  --set frames_per_sequence=3 --set frame_step=1 --set buffer_augmentations=1 --set eval_every=0 --set ckpt_every=4
"$S" evaluate run --data ds --out eval --estimator kabsch-weighted >/dev/null
test -s eval/metrics.json && test -s eval/trajectories.png
if "$S" view ds --out view.rrd 2>view.err; then echo "view ran without the view extra"; exit 1; fi
grep -q "pip install 'simscenes\[view\]'" view.err  # without rerun: one line naming the extra
test ! -e view.rrd
cp "$REPO/examples/test_opencv_pnp.py" .
"$work/venv/bin/python" -m pytest -q -o cache_dir="$work/pytest-cache" test_opencv_pnp.py
echo "package check ok: installed wheel runs the CLI, training on the shipped encoder, and the pytest plugin"
