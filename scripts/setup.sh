#!/usr/bin/env bash
# Install everything simscenes needs (idempotent): what `make setup` runs.
#  - system libraries: LLVM 19's shared library (mitsuba's llvm variant), OSMesa (raster frames off
#    screen), iproute2 (the Ray tests' loopback-only network namespaces); with apt-get on
#    Debian/Ubuntu, elsewhere it names what to install
#  - a venv in $VENV (default .venv) with torch first (TORCH=cpu|cuda|keep: scripts/install_torch.sh),
#    then simscenes[test,view,ray,tensorboard] in one `pip install` (nothing is fixed up after it) and `pip check`
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv}
die() { echo "setup: $*" >&2; exit 1; }

# system libraries
if command -v dpkg >/dev/null 2>&1 && command -v apt-get >/dev/null 2>&1; then
  need=()
  for pkg in libllvm19 libosmesa6 iproute2; do
    dpkg -s "$pkg" >/dev/null 2>&1 || need+=("$pkg")
  done
  if [ ${#need[@]} -gt 0 ]; then
    if [ "$(id -u)" -eq 0 ]; then
      SUDO=""
    elif command -v sudo >/dev/null 2>&1; then
      SUDO="sudo"
    else
      die "missing Debian packages ${need[*]}: as root, run: apt-get install ${need[*]}"
    fi
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need[@]}"
  fi
else
  echo "setup: no apt-get here: install LLVM 19's shared library (libLLVM.so.19), OSMesa (libOSMesa.so) and" \
    "iproute2 with this system's package manager; continuing with the Python part" >&2
fi

# the venv
if [ ! -x "$VENV/bin/python" ]; then
  python3 -c "import ensurepip, venv" 2>/dev/null ||
    die "python3 cannot make a venv: install python3-venv (Debian/Ubuntu: apt-get install python3-venv)"
  python3 -m venv "$VENV"
fi
bash scripts/install_torch.sh "$VENV"
"$VENV/bin/pip" --disable-pip-version-check -q install -e ".[test,view,ray,tensorboard]"
"$VENV/bin/pip" --disable-pip-version-check check
"$VENV/bin/python" -c "import mitsuba, pyrender, OpenEXR, torch, cv2; print('simscenes setup ok: torch', torch.__version__)"
