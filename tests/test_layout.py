"""The package's layout: imports point downward only, and the top level stays light.

Each folder of `anno_drake/` is a layer (the order in `anno_drake/__init__.py`'s docstring); a
module may import from its own folder or a lower one, never a higher one, and the modules of
one folder import each other without a cycle. Every import statement counts, the ones inside
functions too: a lazy import is still a dependency.
"""

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

import anno_drake

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "anno_drake"
# Bottom first. `cli` and `command` (the console script) are modules at the package's top
# level. The package itself, whose `__init__` exports names lazily and imports none of the
# package's modules, shares the top layer with `command`: only the console script may import
# from it (its `__version__`).
LAYERS = ["common", "arm", "systems", "bell", "harness", "labs", "viz", "sweep", "grade", "cli",
          "command"]


def _ModuleName(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_ModuleName(path): path for path in sorted(PACKAGE.rglob("*.py"))}


def _Layer(module: str) -> int:
    """The layer of a module of the package; the package itself counts as the top."""
    parts = module.split(".")
    if len(parts) == 1:
        return LAYERS.index("command")
    return LAYERS.index(parts[1])


def _Imports(path: Path) -> list[tuple[int, str]]:
    """(line, module) for every import of the package's modules in a file, at any depth."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, f"{path}:{node.lineno}: a relative import"
            # `from anno_drake.viz import plots` imports the module `anno_drake.viz.plots`.
            names = [f"{node.module}.{alias.name}" if f"{node.module}.{alias.name}" in MODULES
                     else node.module for alias in node.names]
        else:
            continue
        found += [(node.lineno, name) for name in names
                  if name == "anno_drake" or name.startswith("anno_drake.")]
    return found


def test_every_folder_is_a_layer():
    folders = {path.name for path in PACKAGE.iterdir()
               if path.is_dir() and (path / "__init__.py").exists()}
    modules = {path.stem for path in PACKAGE.glob("*.py")} - {"__init__"}
    assert folders | modules == set(LAYERS)
    assert all((folder / "__init__.py").exists() for folder in PACKAGE.iterdir()
               if folder.is_dir() and folder.name != "__pycache__")


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_point_downward(module):
    upward = [f"line {line}: {target}" for line, target in _Imports(MODULES[module])
              if _Layer(target) > _Layer(module)]
    assert not upward, f"{module} imports from a higher layer: " + "; ".join(upward)


def test_no_cycle_within_a_folder():
    graph = {module: {target for _, target in _Imports(path)
                      if target in MODULES and target != module
                      and target.split(".")[:2] == module.split(".")[:2]}
             for module, path in MODULES.items()}
    done, active = set(), []

    def Visit(module):
        if module in active:
            cycle = active[active.index(module):] + [module]
            pytest.fail("import cycle: " + " -> ".join(cycle))
        if module in done:
            return
        active.append(module)
        for target in sorted(graph[module]):
            Visit(target)
        active.pop()
        done.add(module)

    for module in sorted(graph):
        Visit(module)


def test_the_checks_see_lazy_imports():
    # cli imports the harness inside functions only; the check must see those imports.
    targets = {target for _, target in _Imports(MODULES["anno_drake.cli"])}
    assert "anno_drake.harness.roles" in targets


def test_version_is_pyproject_version():
    version = re.search(r'^version = "(.+)"$', (ROOT / "pyproject.toml").read_text(), re.M)[1]
    assert anno_drake.__version__ == version
    # The fallback for a source tree that is not installed says the same.
    assert f'__version__ = "{version}"' in (PACKAGE / "__init__.py").read_text()


def test_import_is_light_and_exports_resolve():
    # The command line installs its Ctrl-C hook before pydrake and numpy load (see cli.py).
    code = ("import sys, anno_drake; "
            "print(sorted({'pydrake', 'numpy'} & set(sys.modules)))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            check=True)
    assert result.stdout.strip() == "[]"
    assert set(anno_drake.__all__) <= set(dir(anno_drake))
    for name in anno_drake.__all__:
        assert getattr(anno_drake, name) is not None, name
    with pytest.raises(AttributeError):
        anno_drake.NoSuchName  # noqa: B018
