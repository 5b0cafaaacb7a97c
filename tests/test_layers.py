"""The layers: the core (``workbench``) imports nothing of the application (``models``,
``service``, ``studies``), and the scenes (``models``) build on the core only.

Every import of every module is read with :mod:`ast` -- at the top, inside functions and
under ``if``/``try`` alike -- and so is an ``importlib.import_module``/``__import__`` of a
constant name.  The core finds the scenes as plugins (the ``fsi_workbench.scenes`` entry
point, :func:`workbench.scene.scenes`), which is no import.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
APPLICATION = ("models", "service", "studies")
#: package -> top-level packages of this repository it must not import
FORBIDDEN = {"workbench": set(APPLICATION), "models": {"service", "studies"}}


def module_name(path: Path, root: Path = ROOT) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path: Path, root: Path = ROOT) -> list[tuple[int, str]]:
    """``(line, absolute module name)`` of every import in ``path``, by line."""
    name = module_name(path, root)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[:len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            out.append((node.lineno, target))
        elif (isinstance(node, ast.Call) and node.args
              and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)
              and (getattr(node.func, "attr", None) == "import_module"
                   or getattr(node.func, "id", None) in ("import_module", "__import__"))):
            out.append((node.lineno, node.args[0].value))
    return sorted(out)


def violations(path: Path, forbidden: set[str], root: Path = ROOT) -> list[str]:
    return [f"{path.relative_to(root)}:{line}: imports {target}"
            for line, target in imports(path, root) if target.split(".")[0] in forbidden]


def sources(package: str) -> list[Path]:
    return sorted((ROOT / package).rglob("*.py"))


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_layers(package):
    assert sources(package)
    found = [v for p in sources(package) for v in violations(p, FORBIDDEN[package])]
    assert not found, "\n".join(found)


def test_every_form_of_import_is_read(tmp_path):
    pkg = tmp_path / "workbench"
    pkg.mkdir()
    src = pkg / "demo.py"
    src.write_text("import os\n"
                   "from . import params\n"
                   "def f():\n"
                   "    import models\n"
                   "    from service.app import app\n"
                   "    try:\n"
                   "        from studies import bench\n"
                   "    except ImportError:\n"
                   "        pass\n"
                   "    return importlib.import_module('models.turek_hron')\n")
    assert imports(src, tmp_path) == [(1, "os"), (2, "workbench"), (4, "models"),
                                      (5, "service.app"), (7, "studies"),
                                      (10, "models.turek_hron")]
    assert len(violations(src, FORBIDDEN["workbench"], tmp_path)) == 4
