"""The `anno-drake` console script: through the installed entry point (a subprocess) and in
process. Each subcommand must be its script, arguments, messages and exit status included."""

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
from lab_scripts import LoadScript

from anno_drake import command

ROOT = Path(__file__).resolve().parent.parent
# The entry point `pip install -e .` writes beside the interpreter.
ENTRY_POINT = Path(sys.executable).with_name("anno-drake")


def _Installed(*arguments, cwd=None) -> subprocess.CompletedProcess:
    assert ENTRY_POINT.exists(), (f"{ENTRY_POINT} is missing: install the project "
                                  "(pip install -e .) so that its console script is made")
    return subprocess.run([str(ENTRY_POINT), *arguments], capture_output=True, text=True,
                          cwd=cwd or ROOT, timeout=300)


def _Words(text: str) -> str:
    return " ".join(text.split())


def test_version_is_the_package_version():
    version = re.search(r'^version = "(.+)"$', (ROOT / "pyproject.toml").read_text(), re.M)[1]
    result = _Installed("--version")
    assert (result.returncode, result.stdout, result.stderr) == (0, f"anno-drake {version}\n", "")


@pytest.mark.parametrize("arguments", [[], ["--help"], ["-h"]])
def test_help_lists_every_subcommand_in_one_line(capsys, arguments):
    assert command.main(arguments) == 0
    lines = capsys.readouterr().out.splitlines()
    names = [entry.name for entry in command.SUBCOMMANDS if entry.available()]
    assert {"lab1", "lab2", "lab3", "lab4", "lab5", "report", "bench"} <= set(names)
    for entry in command.SUBCOMMANDS:
        listed = [line for line in lines if line.split()[:1] == [entry.name]]
        assert len(listed) == (1 if entry.available() else 0), entry.name
        if listed:
            assert _Words(listed[0]) == f"{entry.name} {entry.summary}"
    assert all(len(line) <= 100 for line in lines)


def test_the_installed_command_lists_them_too():
    result = _Installed()
    assert result.returncode == 0 and result.stderr == ""
    assert result.stdout.startswith("usage: anno-drake SUBCOMMAND")
    assert "\n  lab5    Lab 5: " in result.stdout


@pytest.mark.parametrize("arguments, words", [
    (["lab6"], "anno-drake: error: unknown subcommand 'lab6' (did you mean 'lab5'?); the "
               "subcommands are lab1, lab2, lab3, lab4, lab5, report, bench"),
    (["--quiet", "lab1"], "anno-drake: error: unknown option '--quiet': options go after the "
                          "subcommand, e.g. 'anno-drake lab1 --quiet'"),
])
def test_unknown_subcommand_or_option_is_one_line_status_2(arguments, words):
    result = _Installed(*arguments)
    assert result.returncode == 2 and result.stdout == ""
    assert len(result.stderr.splitlines()) == 1
    assert result.stderr.startswith(words)


def test_a_lab_subcommand_is_its_script():
    name, script = "lab5", "lab5_bell.py"
    through_command = _Installed(name, "--help")
    direct = subprocess.run([sys.executable, str(ROOT / "diagrams" / script), "--help"],
                            capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert through_command.returncode == direct.returncode == 0
    assert through_command.stdout.startswith(f"usage: anno-drake {name} ")
    # The same text but for the program's name (argparse wraps the usage around it).
    assert (_Words(through_command.stdout.replace(f"anno-drake {name}", "PROG"))
            == _Words(direct.stdout.replace(script, "PROG")))


def test_the_script_exit_status_and_messages_come_through(tmp_path):
    # Refused by the script's own parser before anything is built.
    result = _Installed("lab2", "--gain", "5000")
    assert result.returncode == 2
    assert result.stderr.startswith("anno-drake lab2: error: argument --gain: 5000 /s is too "
                                    "large")
    # A replacement that raises mid-run: the script's status 4 and its frames of the user's file.
    mine = tmp_path / "mine.py"
    mine.write_text(
        "import numpy as np\n"
        "from pydrake.systems.framework import LeafSystem\n"
        "\n"
        "class Mine(LeafSystem):\n"
        "    def __init__(self):\n"
        "        super().__init__()\n"
        "        self.DeclareVectorInputPort('V_WE_desired', 6)\n"
        "        self.DeclareVectorInputPort('arm_state', 12)\n"
        "        self.DeclareVectorOutputPort('velocity_command', 6, self._Calc)\n"
        "\n"
        "    def _Calc(self, context, output):\n"
        "        output.SetFromVector(np.zeros(6)[[0, 1, 2, 3, 4, 9]])\n")
    result = _Installed("lab2", "--quiet", "--use", f"controller={mine}:Mine", cwd=tmp_path)
    assert result.returncode == 4, result.stderr
    assert result.stderr.splitlines() == [
        "error: the controller replacement Mine raised IndexError: index 9 is out of bounds "
        "for axis 0 with size 6 at t = 0.000 s simulated, at mine.py:12 (in _Calc)",
        "  mine.py:12 in _Calc",
        "    output.SetFromVector(np.zeros(6)[[0, 1, 2, 3, 4, 9]])",
    ]


def test_in_process_a_lab_runs_with_its_arguments(tmp_path):
    # Lab 1's settling cut to 0.5 s (the figures are compared, not judged): the same figures
    # from the command and the script show that the arguments reached it.
    through_command, direct = tmp_path / "command.json", tmp_path / "direct.json"
    saved_argv, saved_path = list(sys.argv), list(sys.path)
    assert command.main(["lab1", "--quiet", "--settle-time", "0.5", "--json",
                         str(through_command)]) == 0
    assert (sys.argv, sys.path) == (saved_argv, saved_path)  # (both put back)
    assert LoadScript("lab1_kinematics").main(
        ["--quiet", "--settle-time", "0.5", "--json", str(direct)]) == 0
    assert json.loads(through_command.read_text()) == json.loads(direct.read_text())


def test_in_process_report_and_bench(tmp_path, capsys):
    assert command.main(["report", "--quiet", str(tmp_path)]) == 0
    assert (tmp_path / "report.md").exists()
    # The benchmarks import the modules beside them: the command puts their folder on the
    # path as `python benchmarks/run_benchmarks.py` would.
    assert command.main(["bench", "--help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: anno-drake bench") and "Every benchmark" in out
    assert command.main(["report", "/no/such/folder"]) == 2
    assert "anno-drake report: error: /no/such/folder is not a folder" in capsys.readouterr().err


def test_without_the_source_tree_the_error_says_where_it_looked(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(command, "SOURCE_TREE", tmp_path)
    assert command.main(["lab3", "--help"]) == command.EXIT_NO_SOURCE_TREE == 1
    error = capsys.readouterr().err
    assert len(error.splitlines()) == 1
    assert (f"anno-drake: error: lab3 runs diagrams/lab3_trajectory.py of the project's source "
            f"tree, and there is no {tmp_path / 'diagrams' / 'lab3_trajectory.py'}") in error
    assert "pip install -e ." in error


def test_a_module_subcommand_and_ctrl_c(monkeypatch, capsys):
    calls = []

    class Module:
        @staticmethod
        def main(argv, prog=None):
            calls.append((argv, prog, sys.argv[0]))
            if argv == ["stop"]:
                raise KeyboardInterrupt
            return 5

    monkeypatch.setitem(sys.modules, "anno_drake_test_subcommand", Module)
    fake = command.Subcommand("fake", "a module", module="anno_drake_test_subcommand")
    monkeypatch.setattr(command, "Available", lambda: {"fake": fake})
    assert command.main(["fake", "--x", "1"]) == 5
    assert calls == [(["--x", "1"], "anno-drake fake", "anno-drake fake")]
    assert command.main(["fake", "stop"]) == command.EXIT_INTERRUPTED == 130
    assert capsys.readouterr().err == "interrupted\n"


def test_importing_the_command_is_light():
    code = ("import sys, anno_drake.command; "
            "print(sorted({'pydrake', 'numpy'} & set(sys.modules)))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            check=True)
    assert result.stdout.strip() == "[]"


def test_teleop_is_wired_when_its_module_is_there(capsys):
    teleop = {entry.name: entry for entry in command.SUBCOMMANDS}["teleop"]
    if not teleop.available():
        pytest.skip("anno_drake/viz/teleop.py is not in this tree")
    assert command.main(["teleop", "--help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: anno-drake teleop")
