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
PACKAGES = {"simscenes": REPO / "simscenes", "simscenes_train": REPO / "train"}


def _lint(config: Path | None = None) -> subprocess.CompletedProcess:
    cmd = [str(LINT), "--no-cache"] + (["--config", str(config)] if config else [])
    return subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=300)


def _contracts() -> dict:
    return tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["importlinter"]


def test_the_import_contracts_hold():
    r = _lint()
    n = len(_contracts()["contracts"])
    assert r.returncode == 0 and f"{n} kept, 0 broken" in r.stdout, r.stdout[-3000:] + r.stderr[-2000:]


def _layer_modules(layer: str) -> list[str]:
    return [m.strip() for part in layer.split("|") for m in part.split(":")]


def test_every_module_of_both_packages_is_in_a_layer():
    """Each top-level module of the testbed is in a layer; the method's package is one layer whole."""
    layers = next(c for c in _contracts()["contracts"] if c["type"] == "layers")["layers"]
    listed = {m for layer in layers for m in _layer_modules(layer)}
    have = {"simscenes_train"}
    for p in PACKAGES["simscenes"].iterdir():
        if p.name.startswith("_") or p.name in ("configs", "assets"):
            continue
        if p.suffix == ".py" or (p.is_dir() and (p / "__init__.py").is_file()):
            have.add(f"simscenes.{p.stem}")
    assert have == listed, f"not in a layer: {sorted(have - listed)}; listed but missing: {sorted(listed - have)}"


def _ini(tmp_path, contracts: list[dict]) -> Path:
    cfg = _contracts()
    lines = ["[importlinter]", "root_packages =", *(f"    {p}" for p in cfg["root_packages"]),
             "include_external_packages = True", ""]  # fmt: skip
    for i, c in enumerate(contracts):
        lines += [f"[importlinter:contract:c{i}]", f"name = {c['name']}", f"type = {c['type']}"]
        for key in ("layers", "source_modules", "forbidden_modules"):
            if key in c:
                lines += [f"{key} =", *(f"    {m}" for m in c[key])]
        lines.append("")
    ini = tmp_path / "contracts.ini"
    ini.write_text("\n".join(lines) + "\n")
    return ini


def test_the_contracts_catch_an_upward_and_a_forbidden_import(tmp_path):
    """With datasets placed above outputs (export imports io), and with the method forbidden the
    bench it builds on, the same checker reports both contracts broken."""
    layers = next(c for c in _contracts()["contracts"] if c["type"] == "layers")["layers"]
    i = next(k for k, layer in enumerate(layers) if "simscenes.export" in _layer_modules(layer))
    j = next(k for k, layer in enumerate(layers) if "simscenes.io" in _layer_modules(layer))
    layers[i], layers[j] = layers[j], layers[i]
    r = _lint(_ini(tmp_path, [
        {"name": "reversed", "type": "layers", "layers": layers},
        {"name": "inverted", "type": "forbidden", "source_modules": ["simscenes_train"],
         "forbidden_modules": ["simscenes.bench"]},
    ]))  # fmt: skip
    assert r.returncode != 0 and "0 kept, 2 broken" in r.stdout, r.stdout[-2000:]
    assert "simscenes.export" in r.stdout and "simscenes_train.method" in r.stdout, r.stdout[-2000:]


def test_no_module_uses_another_modules_private_name():
    """``from m import _x`` and ``m._x`` for an imported name ``m`` are what the seams forbid."""
    bad = []
    for root in PACKAGES.values():
        for path in sorted(root.rglob("*.py")):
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


def test_the_testbed_names_no_method_of_the_method_package():
    """Our network is one registered method among others: no testbed module names it (it is found
    through the ``simscenes.methods`` entry points), and only the CLI imports its package."""
    names = ("scr-paper", "scr_paper", "ScrPaper")
    bad = [f"{p.relative_to(REPO)}: {n}" for p in sorted(PACKAGES["simscenes"].rglob("*.py"))
           for n in names if n in p.read_text()]  # fmt: skip
    assert not bad, bad
    importers = sorted(str(p.relative_to(REPO)) for p in PACKAGES["simscenes"].rglob("*.py")
                       if "simscenes_train" in p.read_text())  # fmt: skip
    assert importers == ["simscenes/cli.py"], importers


def test_pyproject_lists_every_package_of_both_folders():
    """The package list is written out (train/ is mapped to simscenes_train): a folder with an
    __init__.py that is not listed would be left out of the wheel, so it fails here first."""
    listed = set(tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    have = set()
    for name, root in PACKAGES.items():
        for init in root.rglob("__init__.py"):
            rel = init.parent.relative_to(root).parts
            have.add(".".join((name, *rel)))
    assert listed == have, f"unlisted: {sorted(have - listed)}; listed but missing: {sorted(listed - have)}"


def test_a_dataset_is_complete_by_one_function():
    """No module compares a dataset.json's status itself: ``layout.is_complete`` is the one test."""
    found = []
    for root in ("simscenes", "train"):
        for path in sorted((REPO / root).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.Compare) and any(
                    isinstance(c, ast.Constant) and c.value == "complete" for c in [node.left, *node.comparators]
                ):
                    found.append(f"{path.relative_to(REPO)}:{node.lineno}")
    assert not found, found
