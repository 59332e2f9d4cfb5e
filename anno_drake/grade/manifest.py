"""A student's submission: a folder with a `manifest.yaml` naming the files that play the roles.

    student: Ada Lovelace
    roles:
      ik: my_ik.py:MyIk                         # Lab 1
      controller: my_controller.py:MyController # Labs 2 and 4
      trajectory: my_trajectory.py:MyTrajectory # Lab 3
      bell_ringer: my_ringer.py:MyRinger        # Lab 5

Any subset of the roles; a role left out is played by the built-in. A spec is `file.py:Name`
(the file relative to the submission's folder) or `package.module:Name`, as the labs' `--use`
takes it. The manifest is read typed (`anno_drake.common.yaml_config`): every problem is one
line naming the file and the field.
"""

from dataclasses import dataclass, field, fields
from pathlib import Path

from anno_drake.common.yaml_config import LoadTypedYaml, ScenarioError, Shown
from anno_drake.sweep.config import Replacements as RolesConfig

MANIFEST_NAME = "manifest.yaml"


@dataclass
class SubmissionManifest:
    """What `manifest.yaml` holds.

    Attributes:
        student: the name the grade is reported under (one line, not empty).
        roles: the role replacements.
    """

    student: str = ""
    roles: RolesConfig = field(default_factory=RolesConfig)


@dataclass(frozen=True)
class Submission:
    """A loaded submission.

    Attributes:
        folder: the submission's folder (absolute).
        student: the student's name.
        use: role -> spec for the roles replaced, each file made absolute.
    """

    folder: Path
    student: str
    use: dict[str, str]


def _ResolveSpec(spec: str, folder: Path, name: str) -> str:
    """A role's spec with its file made absolute; refuses a spec that names nothing there."""
    target, colon, attribute = spec.rpartition(":")
    if not colon or not target or not attribute.isidentifier():
        raise ScenarioError(f"{name} must be 'file.py:Name' or 'module:Name', got {Shown(spec)}")
    if target.endswith(".py") or "/" in target or "\\" in target:
        path = (folder / target).resolve()
        if not path.is_file():
            raise ScenarioError(f"{name}: {target} is not a file in the submission's folder "
                                f"({path} does not exist)")
        return f"{path}:{attribute}"
    if not all(part.isidentifier() for part in target.split(".")):
        raise ScenarioError(f"{name} must be 'file.py:Name' or 'module:Name', got {Shown(spec)}")
    return spec


def LoadSubmission(folder: str | Path) -> Submission:
    """Reads and checks a submission folder's `manifest.yaml`.

    Raises:
        ScenarioError: in one line, naming the manifest and the field: no folder or no
            manifest, malformed YAML, an unknown field (`roles.controler`), an empty or
            multi-line student name, a spec that is not `file.py:Name` or whose file is not
            there.
    """
    folder = Path(folder).resolve()
    if not folder.is_dir():
        raise ScenarioError(f"submission {folder} is not a folder")
    path = folder / MANIFEST_NAME
    try:
        manifest = LoadTypedYaml(SubmissionManifest, path=path, what="manifest")
        student = manifest.student.strip()
        if not student or "\n" in student:
            raise ScenarioError(f"student must be a name on one line, got "
                                f"{Shown(manifest.student)}")
        use = {}
        for item in fields(RolesConfig):
            spec = getattr(manifest.roles, item.name).strip()
            if spec:
                use[item.name] = _ResolveSpec(spec, folder, f"roles.{item.name}")
    except ScenarioError as error:
        message = str(error)
        raise ScenarioError(message if str(path) in message else f"{path}: {message}") from None
    return Submission(folder=folder, student=student, use=use)


def IsSubmission(folder: Path) -> bool:
    """Whether a folder holds a manifest (and so is one submission rather than a class)."""
    return (Path(folder) / MANIFEST_NAME).is_file()
