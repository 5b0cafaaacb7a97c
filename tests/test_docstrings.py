"""No docstring in the sources is longer than 40 lines: a docstring states the contract
(what, parameters, returns, raises); the reasoning and measurements are in docs/."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("workbench", "models", "service", "studies")
MAX_LINES = 40
DOCUMENTED = (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)


def sources() -> list[Path]:
    return sorted(p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py"))


def long_docstrings(path: Path, max_lines: int = MAX_LINES) -> list[str]:
    """``name (n lines)`` of every module, class or function docstring of ``path`` over
    ``max_lines`` lines."""
    tree = ast.parse(path.read_text(), filename=str(path))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, DOCUMENTED):
            doc = ast.get_docstring(node, clean=False)
            n = len(doc.splitlines()) if doc else 0
            if n > max_lines:
                out.append(f"{getattr(node, 'name', '<module>')} ({n} lines)")
    return out


def test_the_sources_are_found():
    assert {p.parent.name for p in sources()} >= set(PACKAGES)


@pytest.mark.parametrize("path", sources(), ids=lambda p: str(p.relative_to(ROOT)))
def test_docstrings_at_most_40_lines(path):
    assert not long_docstrings(path), f"{path.relative_to(ROOT)}: {long_docstrings(path)}"


def test_a_long_docstring_is_caught(tmp_path):
    body = "\n".join(["x"] * (MAX_LINES + 1))
    src = tmp_path / "m.py"
    src.write_text(f'"""{body}"""\n\n\ndef f():\n    """{body}"""\n')
    assert long_docstrings(src) == [f"<module> ({MAX_LINES + 1} lines)",
                                    f"f ({MAX_LINES + 1} lines)"]
