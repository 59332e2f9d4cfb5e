"""Loading a script of `diagrams/` as a module, so that tests call its `main(argv)` in-process."""

import importlib.util
from pathlib import Path

DIAGRAMS = Path(__file__).resolve().parent.parent / "diagrams"


def LoadScript(name: str):
    """The script `diagrams/<name>` (with or without `.py`) as a freshly executed module."""
    path = DIAGRAMS / (name if name.endswith(".py") else f"{name}.py")
    spec = importlib.util.spec_from_file_location(f"diagrams_{path.stem}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
