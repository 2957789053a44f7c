"""Docs that cannot drift: every command line the README and docs/ show parses with the real
argument parser and names files that exist, every relative link resolves, and the keys the
docs list for the robot configuration and the profile are the ones the loaders accept."""

import json
import re
import shlex
from pathlib import Path

import pytest

from cartpush import hardware, profile
from cartpush.cli import UsageError, _join_negative_values, build_parser

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
#: Options whose value is a file the command reads: it must be in the repository.
INPUT_FILES = {"--map", "--reference", "--robot", "--world-obstacles", "--config"}


def _code_lines(doc: Path):
    """(line number, command) of each shell line in the document's fenced code blocks, with
    continuation lines joined, comments dropped and `a && b` split."""
    fence, joined, start = None, "", 0
    for n, line in enumerate(doc.read_text().splitlines(), 1):
        if line.lstrip().startswith("```"):
            fence = None if fence is not None else line.strip()[3:]
            continue
        if fence is None or fence not in ("", "sh", "bash", "console"):
            continue
        if not joined:
            start = n
        joined += line.rstrip("\\").strip() + " "
        if line.endswith("\\"):
            continue
        text = re.sub(r"\s#\s.*$", "", joined).strip()
        joined = ""
        for part in text.split("&&"):
            yield start, part.strip()


def _commands():
    for doc in DOCS:
        for n, line in _code_lines(doc):
            if line.startswith(("cartpush ", "python examples/", "python -m cartpush ")):
                yield pytest.param(line, id=f"{doc.name}:{n}")


@pytest.mark.parametrize("line", list(_commands()))
def test_every_command_line_shown_parses_and_names_files_that_exist(line):
    tokens = shlex.split(line)
    if tokens[0] == "python" and tokens[1] != "-m":
        assert (ROOT / tokens[1]).is_file(), f"{tokens[1]} is not in the repository"
        return
    args = tokens[2:] if tokens[0] == "python" else tokens[1:]
    parser = build_parser()
    if re.search(r"[\[{|]", line):  # a synopsis: the command and every option must exist
        sub = parser._subparsers._group_actions[0].choices  # noqa: SLF001 (argparse keeps them there)
        assert args[0] in sub, f"no command {args[0]!r}"
        known = {s for a in sub[args[0]]._actions for s in a.option_strings}  # noqa: SLF001
        unknown = [t for t in re.findall(r"--[a-z][a-z-]*", line) if t not in known]
        assert not unknown, f"cartpush {args[0]} has no option {unknown}"
        return
    try:
        parsed = parser.parse_args(_join_negative_values(args))
    except UsageError as err:
        pytest.fail(f"does not parse: {line}: {err}")
    if parsed.command == "sweep":  # its SPEC
        assert (ROOT / parsed.spec).is_file(), f"{parsed.spec}: not in the repository"
    for option, value in zip(args, args[1:]):
        if option in INPUT_FILES or (option == "--profile" and value.endswith(".toml")):
            assert (ROOT / value).is_file(), f"{option} {value}: not in the repository"
    assert parsed.command == args[0]


def test_the_shell_lines_are_found():
    lines = [p.values[0] for p in _commands()]
    assert any(s.startswith("cartpush demo") for s in lines) and any("calibrate" in s for s in lines)


_LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.name)
def test_every_relative_link_resolves(doc):
    broken = []
    for target in _LINK.findall(doc.read_text()):
        if re.match(r"[a-z]+:", target) or target.startswith("#"):
            continue  # a web address or an anchor on the page
        path = target.split("#")[0]
        if not (doc.parent / path).exists():
            broken.append(target)
    assert not broken, f"{doc.name}: {broken}"


def _table_keys(doc: Path, heading: str) -> dict[str, set[str]]:
    """{table: keys} from the Markdown table under `heading`: the first column names the table
    (empty: the one above), the second lists its keys in backticks."""
    text = doc.read_text().split(heading, 1)[1]
    out, table = {}, ""
    for line in text.splitlines()[1:]:
        if not line.startswith("|"):
            if out:
                break
            continue
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if cells[1] in ("key", "keys") or set(cells[1]) <= set("-"):
            continue  # the header and the rule under it
        table = cells[0].strip("`") if cells[0] else table
        out.setdefault(table, set()).update(re.findall(r"`([a-z_0-9]+)`", cells[1]))
    return out


def test_the_robot_configuration_keys_documented_are_the_ones_accepted():
    documented = _table_keys(ROOT / "docs" / "architecture.md", "## Robot configuration")
    accepted = {f"[{t}]": keys for t, keys in hardware._TABLES.items()}  # noqa: SLF001
    accepted["[models.NAME]"] = {"firmware", "temperature_offset", *hardware.RANGE_KEYS}
    accepted["[[motors]]"] = set(hardware._MOTOR_KEYS)  # noqa: SLF001
    accepted["(top level)"] = {"profile"}
    assert documented == accepted


def test_the_profile_keys_documented_are_the_ones_accepted():
    documented = _table_keys(ROOT / "docs" / "profiles.md", "## The keys")
    assert documented == {"": {"name"}, "[cart]": profile._CART_KEYS,  # noqa: SLF001
                          "[robot]": profile._ROBOT_KEYS}  # noqa: SLF001


def test_the_profile_written_in_the_docs_is_the_shipped_example():
    block = re.search(r"```toml\n(name = .*?)```", (ROOT / "docs" / "profiles.md").read_text(), re.S).group(1)
    example = ROOT / "examples" / "linen-trolley.toml"
    assert block in example.read_text()
    assert profile.load_profile(str(example)).name == "linen-trolley"


def _documented_metrics() -> dict[str, set[str]]:
    """{command: keys} of docs/architecture.md's metrics.json table, the keys common to every
    command included; what a row says in parentheses (values, notes) is not a key."""
    text = (ROOT / "docs" / "architecture.md").read_text().split("## `metrics.json` (stable keys)", 1)[1]
    intro, table = text.split("| command | keys |", 1)
    common = set(re.findall(r"`([a-z_0-9]+)`", intro.split("Further keys by command")[0])) - {"null"}
    out = {}
    for line in table.splitlines()[2:]:
        if not line.startswith("|"):
            break
        commands, keys = (c.strip() for c in line.strip().strip("|").split("|"))
        while re.search(r"\([^()]*\)", keys):
            keys = re.sub(r"\([^()]*\)", "", keys)
        for command in re.findall(r"`([a-z-]+)`", commands):
            out[command] = common | set(re.findall(r"`([a-z_0-9]+)`", keys))
    return out


U_TURN = ROOT / "cartpush" / "scenarios" / "narrow_u_turn.yaml"


@pytest.mark.slow
@pytest.mark.parametrize(("command", "args"), [
    ("track", ["--reference", ROOT / "examples" / "sharp_sine.csv", "--planner", "lf-mpc"]),
    ("navigate", ["--map", U_TURN, "--start", "2.2,1.2,0", "--goal", "3.6,1.2,0", "--simulation", "kinematic"]),
    ("control", ["--controller", "gob", "--task", "step", "--impact", "200"]),
])
def test_the_metrics_documented_are_the_ones_written(tmp_path, cli, command, args):
    """Short runs of each command (bench's hour-long study is not run here): every key
    docs/architecture.md lists for it is in its metrics.json, and every key written is listed."""
    out = tmp_path / "out"
    r = cli(command, *args, "--out", out)
    assert r.returncode in (0, 1), r.stderr
    written = set(json.loads((out / "metrics.json").read_text()))
    documented = _documented_metrics()[command]
    optional = {  # with --record only; the transport task's own
        "navigate": {"recording"},
        "control": {"rmse_theta2_rad", "cart_mean_error", "cart_final_error", "reached"},
    }.get(command, set())
    assert documented - written <= optional, f"listed, not written: {sorted(documented - written - optional)}"
    assert written <= documented, f"written, not listed: {sorted(written - documented)}"
