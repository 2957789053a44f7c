"""A study as data: the SPEC file of ``cartpush sweep`` and the runs it stands for.

A SPEC is a YAML mapping (a stable interface)::

    command: navigate            # navigate, control or track
    fixed:                       # options every run gets, by their long names without dashes
      simulation: kinematic
    grid:                        # option -> list of values: the cross product
      seed: [0, 1, 2]
      framework:                 # a name that is no option: named bundles of options, varied together
        lf-mpc+gob: {planner: lf-mpc, controller: gob}
        nmpc+pd: {planner: nmpc, controller: pd}
    cases:                       # a list of option mappings, each crossed with the grid
      - {map: maps/depot.yaml, start: [3.5, 7.5, 0], goal: [12, 2.5, -1.5708]}

Every run is the command line ``cartpush COMMAND --option value ... --out DIR/runs/ID``: the
same defaults, the same metrics as the command run by hand. A run's id is a hash of its
command and options as the SPEC writes them (paths before they are resolved), so the same
SPEC names the same runs on any machine and a sweep started again finds what it has done.
Relative paths resolve against the SPEC file's folder. A SPEC with an unknown key, an option
the command does not take, or a value its parser refuses is refused in one line naming it.
"""

from __future__ import annotations

import argparse
import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

#: The commands a sweep runs.
COMMANDS = ("navigate", "control", "track")
KEYS = ("command", "fixed", "grid", "cases")
# Options that name an input file (resolved against the SPEC's folder, shipped to Ray workers);
# --profile only where it names a file rather than a shipped profile.
FILE_OPTIONS = {"map", "world-obstacles", "reference", "robot", "profile", "params"}
# Options a sweep decides, or that would make runs write the same file.
NOT_IN_A_SPEC = {"out": "the sweep gives every run its own --out (DIR/runs/ID)",
                 "record": "every run would write the same recording"}


class SpecError(ValueError):
    """A SPEC refused: the message names the file and the key."""


@dataclass(frozen=True)
class Run:
    """One run of the study: the command and its options (SPEC spelling, SPEC values)."""

    command: str
    options: dict  # option name (long, no dashes) -> value as the SPEC gives it
    files: dict = field(default_factory=dict)  # option -> the resolved path of an input file
    labels: dict = field(default_factory=dict)  # grid bundle -> the name of this run's member
    bundled: tuple = ()  # the options the bundles set

    @property
    def run_id(self) -> str:
        key = json.dumps({"command": self.command, "options": self.options}, sort_keys=True)
        return hashlib.sha256(key.encode()).hexdigest()[:12]

    def argv(self, files: dict | None = None) -> list[str]:
        """The command line (without --out); `files` replaces the resolved input paths (a
        Ray worker's copies)."""
        files = self.files if files is None else files
        out = [self.command]
        for name, value in self.options.items():
            if name in files:
                value = files[name]
            if value is True:
                out.append(f"--{name}")
            elif value is False or value is None:
                continue
            else:
                out.append(f"--{name}={option_text(value)}")
        return out


def option_text(value) -> str:
    """A SPEC value as its command-line text: a list is comma-separated (a pose X,Y,TH)."""
    if isinstance(value, (list, tuple)):
        return ",".join(option_text(v) for v in value)
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else str(value)
    return str(value)


def _options_of(parser: argparse.ArgumentParser, command: str) -> dict[str, argparse.Action]:
    """The long options of `command` (no dashes) and their argparse actions."""
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return {s[2:]: a for a in sub.choices[command]._actions for s in a.option_strings
            if s.startswith("--") and s != "--help"}


def _scalar_or_pose(where: str, value):
    ok = isinstance(value, (str, int, float, bool)) or (
        isinstance(value, list) and value and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                  for v in value))
    if not ok:
        raise SpecError(f"{where}: a value must be a number, a string, true/false or a list of numbers "
                        f"(a pose), got {value!r}")
    return value


def _mapping(where: str, value) -> dict:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise SpecError(f"{where} must be a mapping of option: value, got {type(value).__name__}")
    return value


def load_spec(path: str | Path) -> list[Run]:
    """The runs of the SPEC file at `path`, in a stable order; SpecError naming the problem."""
    import yaml

    from cartpush.documents import read_document

    path = Path(path)
    data = read_document(path, yaml.safe_load, (yaml.YAMLError,), "YAML", SpecError, "study SPEC", "SPEC")
    return runs_of(data, path)


def runs_of(data, path: Path) -> list[Run]:
    """The runs of a parsed SPEC (`path`: where it came from, for messages and paths)."""
    if not isinstance(data, dict):
        raise SpecError(f"{path}: a SPEC is a mapping with the keys {', '.join(KEYS)}")
    unknown = [k for k in data if k not in KEYS]
    if unknown:
        raise SpecError(f"{path}: unknown key '{unknown[0]}' (a SPEC has {', '.join(KEYS)})")
    command = data.get("command")
    if command not in COMMANDS:
        raise SpecError(f"{path}: command must be one of {', '.join(COMMANDS)}, got {command!r}")
    from cartpush.cli import build_parser

    parser = build_parser()
    options = _options_of(parser, command)
    fixed = _mapping(f"{path}: fixed", data.get("fixed"))
    grid = _mapping(f"{path}: grid", data.get("grid"))
    cases = data.get("cases") or [{}]
    if not isinstance(cases, list) or not all(isinstance(c, dict) for c in cases):
        raise SpecError(f"{path}: cases must be a list of option mappings")
    # the grid's axes: an option and its values, or a bundle (a name that is no option) and its
    # named option mappings
    axes = []
    for name, values in grid.items():
        if name not in options and isinstance(values, dict):
            if not values or not all(isinstance(v, dict) for v in values.values()):
                raise SpecError(f"{path}: grid.{name} (a bundle) must map names to option mappings")
            axes.append((name, [(str(label), opts) for label, opts in values.items()]))
        elif not isinstance(values, list) or not values:
            raise SpecError(f"{path}: grid.{name} must be a non-empty list of values")
        else:
            axes.append((None, [(None, {name: v}) for v in values]))
    # every option named anywhere: one the command takes, not one the sweep decides
    named = [(f"fixed.{k}", k) for k in fixed] + [(f"cases[{i}].{k}", k) for i, c in enumerate(cases) for k in c]
    named += [(f"grid.{bundle}.{label}.{k}" if bundle else f"grid.{k}", k)
              for bundle, members in axes for label, opts in members for k in opts]
    for where, name in named:
        if name in NOT_IN_A_SPEC:
            raise SpecError(f"{path}: {where}: not in a sweep: {NOT_IN_A_SPEC[name]}")
        if name not in options:
            raise SpecError(f"{path}: {where}: {command} has no option --{name}")
    sources = [("fixed", set(fixed))] + [(f"grid.{bundle or next(iter(m[0][1]))}", {k for _, o in m for k in o})
                                         for bundle, m in axes]
    for i, (a, keys_a) in enumerate(sources):
        for b, keys_b in sources[i + 1:]:
            if keys_a & keys_b:
                raise SpecError(f"{path}: {sorted(keys_a & keys_b)[0]} is in {a} and {b}: give each option once")
    given = set().union(*(k for _, k in sources))
    for i, case in enumerate(cases):
        twice = sorted(set(case) & given)
        if twice:
            raise SpecError(f"{path}: cases[{i}].{twice[0]} is also in fixed or grid: give each option once")

    runs, seen = [], set()
    for case in cases:
        for members in itertools.product(*(m for _, m in axes)):
            opts, labels, bundled = {**fixed, **case}, {}, []
            for (bundle, _), (label, member) in zip(axes, members):
                opts.update(member)
                if bundle:
                    labels[bundle] = label
                    bundled += sorted(member)
            for name, value in opts.items():
                _scalar_or_pose(f"{path}: {name}", value)
            run = _checked(Run(command, dict(sorted(opts.items())), _files(opts, path.parent), labels,
                               tuple(bundled)), path, parser, options)
            if run.run_id not in seen:  # the same options twice (a case repeated) are one run
                seen.add(run.run_id)
                runs.append(run)
    return runs


def _files(opts: dict, folder: Path) -> dict:
    """The input files among the options, resolved against the SPEC's folder (a --profile
    that names a shipped profile, a --reference that names one of the paper's, is not a file)."""
    from cartpush.planning.references import GENERATORS

    out = {}
    for name, value in opts.items():
        if name in FILE_OPTIONS and isinstance(value, str):
            if (name == "profile" and not value.endswith(".toml")) or (name == "reference" and value in GENERATORS):
                continue
            out[name] = str((folder / value).resolve())
    return out


def _checked(run: Run, path: Path, parser: argparse.ArgumentParser, options: dict) -> Run:
    """The run's command line through the command's own parser (choices, types, flags), and
    its input files present: the first problem, in one line naming the option."""
    from cartpush.cli import UsageError

    for name, value in run.options.items():
        takes_value = options[name].nargs != 0
        if not takes_value and not isinstance(value, bool):
            raise SpecError(f"{path}: {name} is a flag: true or false, got {value!r}")
    for name, file in run.files.items():
        if not Path(file).is_file():
            raise SpecError(f"{path}: {name}: no such file: {file}")
    try:
        parser.parse_args([*run.argv(), "--out", "unused"])
    except UsageError as err:
        raise SpecError(f"{path}: {err.message}") from None
    return run
