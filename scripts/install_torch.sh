#!/usr/bin/env bash
# Install torch into the venv $1, the build chosen by TORCH (no default here: the Makefile passes
# TORCH=cpu unless told otherwise):
#   cpu   the CPU build, torch==2.13.0+cpu, from TORCH_INDEX beside PyPI (default: PyTorch's CPU index;
#         TORCH_INDEX= (empty) takes it from the sources your pip is configured with, as CI does)
#   cuda  torch==2.13.0 from PyPI (its Linux wheels are the CUDA build, several GB)
#   keep  the torch already in the venv (refused if there is none)
# A torch of the chosen kind already in the venv is kept.
set -euo pipefail
VENV=${1:?usage: install_torch.sh VENV}
TORCH=${TORCH:?"set TORCH=cpu, cuda or keep (make setup passes TORCH=cpu unless told otherwise)"}
TORCH_INDEX=${TORCH_INDEX-https://download.pytorch.org/whl/cpu}
VERSION=2.13.0
PY="$VENV/bin/python"
PIP="$VENV/bin/pip --disable-pip-version-check -q"
die() { echo "install_torch: $*" >&2; exit 1; }
has() { "$PY" -c "import torch, sys; sys.exit(0 if $1 else 1)" >/dev/null 2>&1; }
case "$TORCH" in
  keep) has True || die "TORCH=keep, but $VENV has no torch: use TORCH=cpu or TORCH=cuda" ;;
  cpu)
    if ! has "torch.version.cuda is None"; then
      if [ -n "$TORCH_INDEX" ]; then
        $PIP install "torch==$VERSION+cpu" --extra-index-url "$TORCH_INDEX"  # its dependencies: from PyPI
      else
        $PIP install "torch==$VERSION+cpu"
      fi
    fi
    ;;
  cuda) has "torch.version.cuda is not None" || $PIP install "torch==$VERSION" ;;
  *) die "TORCH=$TORCH: use cpu, cuda or keep" ;;
esac
