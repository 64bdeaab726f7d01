"""The README's viewer picture: ``simscenes view`` of a dataset in rerun's own viewer, rendered
off-screen and saved as PNG (needs an X server such as Xvfb and a Vulkan driver such as Mesa's
lavapipe: ``apt-get install xvfb mesa-vulkan-drivers``).

    DISPLAY=:99 python scripts/viewer_picture.py DATASET docs/img/viewer.png

The recording is the one `simscenes view --every 10` writes; its layout is the viewer's own
with tooltips off (the screenshot harness leaves the pointer over the views); the picture is its
3D view.
"""

import os
import subprocess
import sys
import tempfile
from pathlib import Path

from PIL import Image

from simscenes.io.formats import load_dataset
from simscenes.view import blueprint, view


def main(data: str, out_png: str) -> None:
    work = Path(tempfile.mkdtemp(prefix="simscenes-viewer-"))
    view(data, out=work / "view.rrd", every=10)
    ds = load_dataset(data)
    blueprint(ds, ds.splits(), tooltips=False).save("simscenes", work / "picture.rbl")
    env = {**os.environ, "WGPU_BACKEND": "vulkan", "XDG_RUNTIME_DIR": str(work)}
    cmd = [Path(sys.executable).with_name("rerun"), work / "view.rrd", work / "picture.rbl", "--window-size",
           "1200x600", "--screenshot-to", work / "shot.png"]  # fmt: skip
    subprocess.run([str(c) for c in cmd], env=env, check=True, timeout=300)
    img = Image.open(work / "shot.png")
    img = img.crop((0, 0, img.width // 2, img.height))  # the 3D view (the viewer's notices sit top right)
    img.thumbnail((600, 600))
    img.save(out_png, optimize=True)


if __name__ == "__main__":
    main(*sys.argv[1:3])
