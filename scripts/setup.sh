#!/usr/bin/env bash
# Install everything simscenes needs on a fresh Debian machine (idempotent).
#  - Debian: libllvm19 (mitsuba llvm variant), libosmesa6 (pyrender offscreen), iproute2 (the Ray
#    tests' loopback-only network namespaces)
#  - Python venv in .venv: torch 2.13.0 (CPU wheel where offered), the package, pytest,
#    then PyOpenGL 3.1.10 --no-deps (pyrender pins 3.1.0, which breaks OSMesa).
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv}

need=()
for pkg in libllvm19 libosmesa6 iproute2; do
  dpkg -s "$pkg" >/dev/null 2>&1 || need+=("$pkg")
done
if [ ${#need[@]} -gt 0 ]; then
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need[@]}"
fi

if [ ! -x "$VENV/bin/python" ]; then
  python3 -m venv "$VENV"
fi
PIP="$VENV/bin/pip --disable-pip-version-check -q"
if ! "$VENV/bin/python" -c "import torch" >/dev/null 2>&1; then
  $PIP install "torch==2.13.0" || $PIP install torch
fi
$PIP install -e ".[test,view]"
$PIP install --no-deps "PyOpenGL==3.1.10"
"$VENV/bin/python" -c "import mitsuba, pyrender, OpenEXR, torch, cv2; print('simscenes setup ok: torch', torch.__version__)"
