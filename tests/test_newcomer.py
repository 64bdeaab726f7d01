"""What a new user meets first: no side effects of importing, help that names what the code
reads, documented commands that exist, README examples that run clean, one-line usage errors."""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from typer.testing import CliRunner

from simscenes.cli import app
from simscenes.export import EXPORT_FORMATS
from simscenes.io.formats import READERS

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", ROOT / "docs" / "CLI.md"]


def _python(code: str, env_update: dict | None = None, cwd=None) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "PYOPENGL_PLATFORM"}
    env.update(env_update or {})
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, env=env, cwd=cwd, timeout=300
    )


RENDER = """
import os, simscenes
with simscenes.build_scene("tiny") as scene:
    frames = simscenes.render(scene, scene.plans[0].poses[:1])
import OpenGL.platform
print(os.environ.get("PYOPENGL_PLATFORM"), type(OpenGL.platform.PLATFORM).__name__, int(frames[0].rgb.sum() > 0))
"""


def test_importing_changes_no_process_setting_and_rendering_restores_it():
    r = _python("import os, simscenes, simscenes_train; print(os.environ.get('PYOPENGL_PLATFORM'))")
    assert r.returncode == 0 and r.stdout.split() == ["None"], r.stderr
    r = _python(RENDER)  # OSMesa by default, chosen while the renderer is made, the environment left as it was
    assert r.returncode == 0 and r.stdout.split() == ["None", "OSMesaPlatform", "1"], r.stderr


@pytest.mark.slow
def test_a_users_own_opengl_platform_is_respected():
    r = _python(RENDER, {"PYOPENGL_PLATFORM": "egl"})
    assert r.returncode == 0 and r.stdout.split() == ["egl", "EGLPlatform", "1"], r.stderr


def test_the_pytest_plugin_loads_and_changes_no_setting(tmp_path):
    (tmp_path / "test_probe.py").write_text(
        "import os\n"
        "def test_probe(pytestconfig):\n"
        "    assert pytestconfig.pluginmanager.has_plugin('simscenes')\n"
        "    assert 'PYOPENGL_PLATFORM' not in os.environ\n"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("PYOPENGL_PLATFORM", "PYTEST_ADDOPTS")}
    r = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "test_probe.py"],
        capture_output=True, text=True, cwd=tmp_path, env=env, timeout=300,
    )  # fmt: skip
    assert r.returncode == 0, r.stdout + r.stderr


def _help(*args: str) -> str:
    r = CliRunner().invoke(app, [*args, "--help"], terminal_width=400)
    assert r.exit_code == 0, r.output
    return " ".join(r.output.translate({ord(c): " " for c in "│╭╮╰╯─"}).split())  # rich's boxes and wraps


@pytest.mark.parametrize("verb", ["info", "verify", "preview", "view", "export", "train", "localize", "evaluate"])
def test_every_readable_format_is_named_in_the_help_of_a_verb_that_reads_datasets(verb):
    text = _help(verb)
    assert all(f in text for f in READERS), (verb, [f for f in READERS if f not in text])
    if verb == "export":
        assert all(f in text for f in EXPORT_FORMATS)


def test_help_keeps_brackets_and_names_every_log_convert_poses_reads():
    assert "pip install 'simscenes[view]'" in _help("view")
    assert all(tool in _help("convert-poses") for tool in ("DSAC*", "ACE", "hloc"))


def _documented_commands():
    """Every ``simscenes VERB ...`` line of the bash blocks and every command cell of README and CLI.md."""
    for doc in DOCS:
        text = doc.read_text()
        lines = [ln for b in re.findall(r"```bash\n(.*?)```", text, re.S) for ln in b.splitlines()]
        lines += [f"simscenes {c}" for c in re.findall(r"^\| `([^`]+)`", text, re.M)]  # the README's table of verbs
        for ln in lines:
            ln = ln.split("#")[0].replace("\\|", "|").strip()
            if ln.startswith("simscenes "):
                yield doc.name, ln


def test_every_documented_command_names_a_real_verb_and_real_options():
    import typer.main

    root = typer.main.get_command(app)
    seen = 0
    for doc, line in _documented_commands():
        words = line.split()[1:]
        cmd, path = root, ["simscenes"]
        while words and hasattr(cmd, "commands") and words[0] in cmd.commands:
            cmd = cmd.commands[words[0]]
            path.append(words.pop(0))
        opts = {o for p in cmd.params for o in (*p.opts, *p.secondary_opts)} | {"--help"}
        if hasattr(cmd, "commands"):  # the top level: its own options only
            assert words and all(w.strip("[]").startswith("--") or w in ("|", "VERB", "...") for w in words), (
                doc,
                line,
            )
        named = {w.rstrip("]|").split("=")[0] for w in re.findall(r"--[a-z][a-z-]*", line)}
        assert named <= opts, (doc, line, sorted(named - opts))
        seen += 1
    assert seen >= 25  # both documents were read


def test_usage_errors_are_one_line_naming_the_help():
    r = CliRunner().invoke(app, ["generate", "tiny", "--out", "x", "--engine", "nope"], prog_name="simscenes")
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert r.exit_code == 2 and len(lines) == 1 and "--engine" in lines[0] and "simscenes generate --help" in lines[0]


def test_a_bad_set_key_is_named_by_its_set_on_one_line(tmp_path):
    r = CliRunner().invoke(app, ["generate", "tiny", "--out", str(tmp_path / "d"), "--set", "camera.widht=48"])
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert r.exit_code == 2 and len(lines) == 1, r.output
    assert "--set camera.widht=48" in lines[0] and "scenes/tiny (a shipped preset)" in lines[0]
    assert not (tmp_path / "d").exists()


def test_version_and_config_show_and_schema():
    from importlib.metadata import version

    r = CliRunner().invoke(app, ["--version"])
    assert r.exit_code == 0 and r.output.strip() == f"simscenes {version('simscenes')}"
    import yaml

    r = CliRunner().invoke(app, ["config", "show", "train/tiny", "--set", "steps=7"])
    shown = yaml.safe_load(r.output)
    assert r.exit_code == 0 and shown["steps"] == 7 and "lr" in shown  # resolved: overrides and every default
    r = CliRunner().invoke(app, ["config", "show", "tiny"])
    assert r.exit_code == 2 and "--kind" in r.output  # tiny is a scenes, train and pretrain preset
    import json

    from simscenes.config import DatasetConfig

    r = CliRunner().invoke(app, ["config", "schema", "scenes"])
    assert r.exit_code == 0 and json.loads(r.output) == DatasetConfig.model_json_schema()
    r = CliRunner().invoke(app, ["config", "show", "indoor", "--set", "camera.width=99"])
    assert DatasetConfig.model_validate(yaml.safe_load(r.output)).camera.width == 99  # what is shown parses back


def test_the_ray_engine_without_ray_names_the_extra():
    r = _python(
        """
        import sys
        sys.modules["ray"] = None  # as if the [ray] extra were not installed
        from simscenes.engines import make_engine
        from simscenes.errors import SimscenesError
        try:
            make_engine("ray")
        except SimscenesError as err:
            print(err)
        """
    )
    assert r.returncode == 0 and "pip install 'simscenes[ray]'" in r.stdout, r.stdout + r.stderr


@pytest.mark.slow
def test_readme_python_examples_run_clean(simscenes_dataset, tmp_path):
    """The README's Python API and testing-kit blocks, as written (DIR: a generated dataset):
    exit 0 and nothing on stderr, at exit either."""
    text = (ROOT / "README.md").read_text()
    blocks = [b for b in re.findall(r"```python\n(.*?)```", text, re.S) if "simscenes" in b]
    assert len(blocks) >= 2
    code = "\n".join(blocks).replace('"DIR"', repr(str(simscenes_dataset())))
    code = code.replace("    ...\n", "    pass\n")
    r = _python(code, cwd=tmp_path)
    assert r.returncode == 0 and r.stderr == "", r.stderr


@pytest.mark.slow
def test_every_documented_verb_runs_on_tiny_data(tmp_path):
    """Each verb README.md and docs/CLI.md document, run once as documented, on tiny data, in the
    order a user would (exit 0); a verb documented without a run here fails the test."""
    import shutil

    import numpy as np
    import pycolmap
    from scipy.spatial.transform import Rotation

    import simscenes
    from simscenes import geometry as geo

    t = tmp_path
    d = str(t / "ds")

    def undistort_input() -> list[str]:  # the COLMAP export seen through a lens with k1 = 0.05
        shutil.copytree(t / "col", t / "distorted")
        rec = pycolmap.Reconstruction(str(t / "distorted" / "sparse" / "0"))
        for cid, cam in list(rec.cameras.items()):
            fx, fy, cx, cy = cam.params
            rec.cameras[cid] = pycolmap.Camera(model="OPENCV", width=cam.width, height=cam.height,
                                               params=[fx, fy, cx, cy, 0.05, 0, 0, 0], camera_id=cid)  # fmt: skip
        rec.write(str(t / "distorted" / "sparse" / "0"))
        return ["undistort", str(t / "distorted"), "--out", str(t / "pinhole")]

    def dsac_log() -> list[str]:  # a DSAC*-style log of the test frames' true poses (world-to-camera, w first)
        ds = simscenes.load_dataset(d)
        lines = []
        for i, T in enumerate(ds.poses("test", "seq-00")):
            T_cw = geo.invert_pose(T)
            x, y, z, w = Rotation.from_matrix(T_cw[:3, :3]).as_quat()
            lines.append(f"seq-00-frame-{i:06d}.color.png {w} {x} {y} {z} {' '.join(map(str, T_cw[:3, 3]))} 0 0 1")
        (t / "poses_tiny_.txt").write_text("\n".join(lines) + "\n")
        return ["convert-poses", str(t / "poses_tiny_.txt"), "--data", str(t / "dsac"), "--out", str(t / "conv.txt")]

    runs = [
        ("generate", lambda: ["generate", "tiny", "--out", d, "--quiet"]),
        ("verify", lambda: ["verify", d, "--deep"]),
        ("info", lambda: ["info", d, "--sparsity", "count:15", "--label-stride", "8"]),
        ("preview", lambda: ["preview", d, "--out", str(t / "p.png"), "--frames", "2"]),
        ("export", lambda: ["export", d, "--format", "colmap", "--out", str(t / "col"), "--quiet"]),
        ("export", lambda: ["export", d, "--format", "7scenes", "--resample", "--out", str(t / "7s"), "--quiet"]),
        ("export", lambda: ["export", d, "--format", "dsac", "--calibration", "matrix", "--out", str(t / "dsac")]),
        ("undistort", undistort_input),
        ("export-scene", lambda: ["export-scene", "tiny", "--out", str(t / "scene.glb")]),
        ("train", lambda: ["train", "tiny", "--data", d, "--out", str(t / "run"), "--quiet", "--set", "steps=4"]),
        ("localize", lambda: ["localize", str(t / "run"), "--data", d, "--out", str(t / "poses.txt")]),
        ("evaluate", lambda: ["evaluate", str(t / "run"), "--data", d, "--out", str(t / "ev")]),
        ("evaluate", lambda: ["evaluate", "--poses", str(t / "poses.txt"), "--data", d, "--out", str(t / "ev2")]),
        ("convert-poses", dsac_log),
        ("pretrain", lambda: ["pretrain", "tiny", "--out", str(t / "pre"), "--quiet", "--workers", "1"]),
        (
            "ablate",
            lambda: [
                "ablate",
                "sparsity",
                "--quick",
                "--quiet",
                "--out",
                str(t / "sw"),
                "--setting",
                "dense",
                "--variant",
                "full",
                "--methods",
                "scr-paper",
            ],
        ),  # fmt: skip
        ("config", lambda: ["config", "show", "indoor"]),
        ("config", lambda: ["config", "schema", "sweep"]),
        ("--version", lambda: ["--version"]),
    ]
    if importlib.util.find_spec("rerun") is not None:
        runs.append(("view", lambda: ["view", d, "--eval", str(t / "ev"), "--out", str(t / "v.rrd")]))
    documented = {line.split()[1] for _, line in _documented_commands() if not line.split()[1].startswith("[")}
    documented = {v.split("|")[0] for v in documented}  # `--version | --install-completion`
    documented -= {"VERB"} | ({"view"} if importlib.util.find_spec("rerun") is None else set())
    assert documented <= {v for v, _ in runs}, sorted(documented - {v for v, _ in runs})
    for verb, args in runs:
        r = CliRunner().invoke(app, args())
        assert r.exit_code == 0, (verb, r.output)
    assert np.isfinite(np.loadtxt(t / "conv.txt", usecols=range(3, 19))).all()
