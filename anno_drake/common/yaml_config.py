"""Typed YAML files read safely: a scenario's file with overrides laid on it, every field named.

`LoadTypedYaml` reads a file (or text), lays YAML overrides on it in order (a mapping merged
into a mapping, anything else replaced), checks each key against the schema (a dataclass, or a
Drake config struct such as `MultibodyPlantConfig` with its `__fields__`), and hands the values
to Drake's `yaml_load_typed` with the schema's defaults for what is left out. Every problem is
one `ScenarioError` line that names the field or the place in the file.
"""

import copy
import dataclasses
import re
import reprlib
import typing
from collections.abc import Sequence
from pathlib import Path

import yaml
from pydrake.common.yaml import yaml_load_typed

# What a scenario file may be: a few hundred bytes of YAML, a few mappings deep.
MAX_SCENARIO_BYTES = 1_000_000
MAX_NESTING = 16

# YAML 1.2's floats: PyYAML follows YAML 1.1, where a float needs a dot, so `5e-3` and `1e9`
# would be strings.
_YAML12_FLOAT = re.compile(r"^[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?$")
_MERGE_TAG = "tag:yaml.org,2002:merge"

# Values quoted in errors are cut short: a file may hold a huge or self-referencing value (YAML
# aliases), and an error is one line.
_SHOWN = reprlib.Repr()
_SHOWN.maxlevel, _SHOWN.maxlist, _SHOWN.maxdict = 3, 8, 6
_SHOWN.maxstring = _SHOWN.maxother = 60


class ScenarioError(ValueError):
    """A scenario (or config) file or value is malformed; the message names the field."""


def Shown(value, limit: int = 100) -> str:
    """A value as quoted in a one-line error: its repr, cut short."""
    text = _SHOWN.repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


class _NoAliasDumper(yaml.SafeDumper):
    """Writes a value shared by aliases in full at each place (for Drake's reader)."""

    def ignore_aliases(self, data):
        return True


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader that also reads YAML 1.2's floats (5e-3, 1e9) as numbers, and
    refuses nesting deeper than MAX_NESTING."""

    _depth = 0
    what = "the scenario"

    def compose_node(self, parent, index):
        # PyYAML composes nested nodes recursively: a deep enough file would raise
        # RecursionError from inside it. Counting the depth stops it first.
        self._depth += 1
        try:
            if self._depth > MAX_NESTING:
                line = self.peek_event().start_mark.line + 1
                raise ScenarioError(
                    f"{self.what} is nested more than {MAX_NESTING} deep (at line {line}); "
                    "its fields are at most a few mappings deep"
                )
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


# Added after YAML 1.1's int resolver, so that "10" stays an int and only what is no int or
# 1.1 float (an exponent without a dot) is read by this one.
_Loader.add_implicit_resolver("tag:yaml.org,2002:float", _YAML12_FLOAT,
                              list("-+0123456789."))


def _one_line(error: yaml.YAMLError) -> str:
    """A YAML error in one line: what is wrong and where (PyYAML's own message spans lines)."""
    problem = getattr(error, "problem", None)
    mark = getattr(error, "problem_mark", None)
    if problem and mark is not None:
        return f"{problem} at line {mark.line + 1}, column {mark.column + 1}"
    return " ".join(str(error).split())


def _check_duplicates(node, path: str = "", seen: set | None = None) -> None:
    """Names a key given twice in the same mapping, at any depth (PyYAML keeps the last)."""
    # Each node once: aliases share nodes, and nested aliases would otherwise be walked an
    # exponential number of times.
    seen = set() if seen is None else seen
    if id(node) in seen:
        return
    seen.add(id(node))
    if isinstance(node, yaml.MappingNode):
        lines = {}
        for key_node, value_node in node.value:
            if key_node.tag == _MERGE_TAG:
                continue
            key = key_node.value if isinstance(key_node, yaml.ScalarNode) else None
            name = f"{path}.{key}" if path else str(key)
            if key is not None:
                line = key_node.start_mark.line + 1
                if key in lines:
                    raise ScenarioError(
                        f"field '{name}' is given twice (lines {lines[key]} and {line})"
                    )
                lines[key] = line
            _check_duplicates(value_node, name, seen)
    elif isinstance(node, yaml.SequenceNode):
        for index, item in enumerate(node.value):
            _check_duplicates(item, f"{path}[{index}]", seen)


def ParseYamlText(text: str, what: str = "the scenario"):
    """YAML text as Python values, checked for depth and duplicate keys.

    Args:
        text: the YAML.
        what: how errors name the text ("the scenario", "--scenario-text '...'").

    Returns:
        The document's value (None for an empty or comment-only text).

    Raises:
        ScenarioError: malformed YAML, nesting deeper than MAX_NESTING, a key given twice.
    """
    try:
        loader = _Loader(text)
        loader.what = what
        try:
            node = loader.get_single_node()
            if node is None:
                return None
            _check_duplicates(node)
            return loader.construct_document(node)
        finally:
            loader.dispose()
    except yaml.YAMLError as error:
        raise ScenarioError(f"{what} is not valid YAML: {_one_line(error)}") from error


def ReadYamlFile(path: Path, what: str = "scenario") -> str:
    """The text of a YAML file; a ScenarioError for what is not a UTF-8 text file.

    Args:
        path: the file.
        what: what the file is, for the errors ("scenario file ... does not exist").
    """
    if not path.exists():
        raise ScenarioError(f"{what} file {path} does not exist")
    if path.is_dir():
        raise ScenarioError(f"{what} path {path} is a directory, not a YAML file")
    try:
        size = path.stat().st_size
        if size > MAX_SCENARIO_BYTES:
            raise ScenarioError(
                f"{what} file {path} is {size} bytes, more than a {what} can need "
                f"({MAX_SCENARIO_BYTES})"
            )
        raw = path.read_bytes()
    except OSError as error:
        raise ScenarioError(f"cannot read {what} file {path}: {error.strerror}") from error
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise ScenarioError(f"{what} file {path} is UTF-16 text; save it as UTF-8")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        raise ScenarioError(
            f"{what} file {path} is not UTF-8 text (byte 0x{raw[error.start]:02x} at offset "
            f"{error.start}): a {what} is a YAML text file"
        ) from error
    if "\0" in text:
        raise ScenarioError(f"{what} file {path} contains NUL bytes: not a YAML text file")
    return text


def _FieldDefaults(schema) -> dict:
    """Each field of a dataclass or a Drake config struct, with its default value."""
    default = schema()
    if dataclasses.is_dataclass(schema):
        names = [item.name for item in dataclasses.fields(schema)]
    else:
        names = [item.name for item in schema.__fields__]
    return {name: getattr(default, name) for name in names}


def _ListItemSchema(schema, key: str):
    """The dataclass a list field of a dataclass holds (`faults: list[FaultConfig]`), or None
    for a list of numbers."""
    if not dataclasses.is_dataclass(schema):
        return None
    hint = typing.get_type_hints(schema).get(key)
    arguments = typing.get_args(hint) if typing.get_origin(hint) is list else ()
    if len(arguments) == 1 and dataclasses.is_dataclass(arguments[0]):
        return arguments[0]
    return None


def _IsStruct(value) -> bool:
    return dataclasses.is_dataclass(value) or hasattr(type(value), "__fields__")


def CheckFields(data, schema, path: str = "", what: str = "the scenario") -> None:
    """Names unknown keys and wrong kinds with their full path (yaml_load_typed does not).

    Args:
        data: the parsed YAML.
        schema: a dataclass or a Drake config struct (with `__fields__`); nested ones are
            checked in turn.
        path: the dotted name of `data` in the whole file ("" at the top).
        what: how errors name the top level.
    """
    if not isinstance(data, dict):
        raise ScenarioError(f"{path or what} must be a mapping of fields, got {Shown(data)}")
    defaults = _FieldDefaults(schema)
    for key, value in data.items():
        name = f"{path}.{key}" if path else str(key)
        if key not in defaults:
            raise ScenarioError(f"unknown field '{name}'; known fields: {', '.join(defaults)}")
        if value is None:
            # `bell:` followed by nothing (a truncated file, a value forgotten): YAML reads it as
            # null, and keeping the default would hide the mistake.
            raise ScenarioError(f"{name} is given no value")
        default = defaults[key]
        if _IsStruct(default):
            CheckFields(value, type(default), name, what)
        elif isinstance(default, bool):
            if not isinstance(value, bool):
                raise ScenarioError(f"{name} must be true or false, got {Shown(value)}")
        elif isinstance(default, (int, float)):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ScenarioError(f"{name} must be a number, got {Shown(value)}")
        elif isinstance(default, str):
            if not isinstance(value, str):
                raise ScenarioError(f"{name} must be a string, got {Shown(value)}")
        elif isinstance(default, list) and _ListItemSchema(schema, key) is not None:
            if not isinstance(value, list):
                raise ScenarioError(f"{name} must be a list, got {Shown(value)}")
            for index, item in enumerate(value):
                CheckFields(item, _ListItemSchema(schema, key), f"{name}[{index}]", what)
        elif isinstance(default, list):
            if not isinstance(value, list) or not all(
                isinstance(item, (int, float)) and not isinstance(item, bool) for item in value
            ):
                raise ScenarioError(f"{name} must be a list of numbers, got {Shown(value)}")


def MergeYaml(base, override):
    """`override` laid on `base`: mappings merged key by key at every depth, anything else
    (a number, a list) replaced. Neither argument is changed."""
    if not (isinstance(base, dict) and isinstance(override, dict)):
        return copy.deepcopy(override)
    merged = copy.deepcopy(base)
    for key, value in override.items():
        merged[key] = MergeYaml(merged[key], value) if key in merged else copy.deepcopy(value)
    return merged


def LoadTypedYaml(schema, *, path: Path | None = None, text: str | None = None,
                  overrides: Sequence[str] = (), what: str = "scenario"):
    """Reads a typed YAML file (or text), lays the overrides on it and fills in the defaults.

    Numbers are read as a person writes them (`5e-3` and `1e9` too, which YAML 1.1 would read
    as strings). `{}` is all defaults; an empty file is refused, as a truncated one would be.

    Args:
        schema: the dataclass to read (its defaults fill in what the file leaves out).
        path: the file; with neither path nor text, the schema's defaults.
        text: YAML text instead of a file.
        overrides: YAML mappings laid on the file in order (each is one `--scenario-text`).
        what: what is read, for the errors ("scenario").

    Returns:
        The schema's instance (unchecked beyond the kinds of its fields).

    Raises:
        ScenarioError: in one line, naming the field or the place in the file.
    """
    raw = {}
    if path is not None:
        text = ReadYamlFile(Path(path), what)
    if text is not None:
        raw = ParseYamlText(text, f"the {what}")
        if raw is None:
            raise ScenarioError(
                f"the {what} is empty (no fields): give the fields to change, or {{}} for the "
                "defaults"
            )
        CheckFields(raw, schema, "", f"the {what}")
    for override in overrides:
        label = f"--{what}-text {Shown(override, 60)}"
        layer = ParseYamlText(override, label)
        if not isinstance(layer, dict):
            raise ScenarioError(
                f"{label} must be a YAML mapping such as '{{duration: 10}}', got {Shown(layer)}"
            )
        CheckFields(layer, schema, "", label)
        raw = MergeYaml(raw, layer)
    # Drake reads the values PyYAML read, written back as YAML: each float by its shortest
    # repr, which reads back to the same double, so both parsers see the same numbers.
    return yaml_load_typed(schema=schema, data=yaml.dump(raw, Dumper=_NoAliasDumper),
                           defaults=schema())
