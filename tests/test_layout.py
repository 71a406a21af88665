"""The packages' layout: dependencies point one way (study -> ocp -> models), and the
result schema's file names stand in one module of the application."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def imported_modules(path: Path) -> set[str]:
    """Every module a file imports, at any depth (function-level imports included)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            names.add(node.module)
    return names


@pytest.mark.parametrize("package, above", [("models", ("ocp", "study")), ("ocp", ("study",))])
def test_dependencies_point_one_way(package, above):
    upward = {f"{path.relative_to(ROOT)}: {name}"
              for path in sorted((ROOT / package).rglob("*.py"))
              for name in imported_modules(path)
              if name.split(".")[0] in above}
    assert not upward


@pytest.mark.parametrize("name", ["summary.json", "solution.csv", "solution_arcs.csv",
                                  "comparison.csv", "comparison_trajectories.csv"])
def test_each_result_file_is_named_in_one_module(name):
    modules = [path.relative_to(ROOT).as_posix()
               for package in ("models", "ocp", "study")
               for path in sorted((ROOT / package).rglob("*.py"))
               if f'"{name}"' in path.read_text(encoding="utf-8")]
    assert modules == ["study/schema.py"]


def test_the_dependency_check_sees_an_upward_import(tmp_path):
    """The checker is not blind: a file that imports the application is caught."""
    bad = tmp_path / "engine.py"
    bad.write_text("def f():\n    from study.io import write_csv\n    import study.cli\n")
    assert {"study.io", "study.cli"} <= imported_modules(bad)
