"""The layering: import-linter's contracts (pyproject.toml: layers point down, no cycles), every
module in a layer, and no production module using another module's private name."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import tomllib
from conftest import REPO

LINT = Path(sys.executable).parent / "lint-imports"
PACKAGES = ("simscenes", "simscenes_train")


def _lint(config: Path | None = None) -> subprocess.CompletedProcess:
    cmd = [str(LINT), "--no-cache"] + (["--config", str(config)] if config else [])
    return subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=300)


def _contracts() -> dict:
    return tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["importlinter"]


def test_the_import_contracts_hold():
    r = _lint()
    assert r.returncode == 0 and "2 kept, 0 broken" in r.stdout, r.stdout[-3000:] + r.stderr[-2000:]


def test_every_module_of_both_packages_is_in_a_layer():
    layers = next(c for c in _contracts()["contracts"] if c["type"] == "layers")["layers"]
    listed = {m.strip() for layer in layers for m in layer.split("|")}
    have = set()
    for pkg in PACKAGES:
        for p in (REPO / pkg).iterdir():
            if p.name.startswith("_") or p.name in ("configs", "assets"):
                continue
            if p.suffix == ".py" or (p.is_dir() and (p / "__init__.py").is_file()):
                have.add(f"{pkg}.{p.stem}")
    assert have == listed, f"not in a layer: {sorted(have - listed)}; listed but missing: {sorted(listed - have)}"


def test_the_layers_contract_catches_an_upward_import(tmp_path):
    """With io placed above export (export imports io), the same checker reports the contract broken."""
    cfg = _contracts()
    layers = next(c for c in cfg["contracts"] if c["type"] == "layers")["layers"]
    i, j = layers.index("simscenes.export | simscenes.preview | simscenes.integrity"), layers.index("simscenes.io")
    layers[i], layers[j] = layers[j], layers[i]
    lines = ["[importlinter]", "root_packages =", *(f"    {p}" for p in cfg["root_packages"]), "",
             "[importlinter:contract:layers]", "name = reversed", "type = layers", "layers =",
             *(f"    {layer}" for layer in layers)]  # fmt: skip
    ini = tmp_path / "reversed.ini"
    ini.write_text("\n".join(lines) + "\n")
    r = _lint(ini)
    assert r.returncode != 0 and "BROKEN" in r.stdout and "simscenes.export" in r.stdout, r.stdout[-2000:]


def test_no_module_uses_another_modules_private_name():
    """``from m import _x`` and ``m._x`` for an imported name ``m`` are what the seams forbid."""
    bad = []
    for pkg in PACKAGES:
        for path in sorted((REPO / pkg).rglob("*.py")):
            if "configs" in path.parts or "assets" in path.parts:
                continue
            tree = ast.parse(path.read_text())
            imported = set()
            for node in ast.walk(tree):
                if isinstance(node, ast.ImportFrom):
                    for a in node.names:
                        if a.name.startswith("_") and not a.name.startswith("__"):
                            bad.append(f"{path.relative_to(REPO)}:{node.lineno} imports {a.name}")
                        imported.add(a.asname or a.name)
                elif isinstance(node, ast.Import):
                    imported.update((a.asname or a.name).split(".")[0] for a in node.names)
            for node in ast.walk(tree):
                if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
                    if isinstance(node.value, ast.Name) and node.value.id in imported:
                        bad.append(f"{path.relative_to(REPO)}:{node.lineno} uses {node.value.id}.{node.attr}")
    assert not bad, bad
