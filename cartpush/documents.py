"""Reading the text files a user hands in (maps' YAML, robot configurations, world
obstacles): every way the reading can fail as one line naming the file."""

from __future__ import annotations

from pathlib import Path


def read_document(path: str | Path, parse, parse_errors, fmt: str, error: type[ValueError], missing: str,
                  unreadable: str):
    """`parse(text)` of the file at `path`. Raises `error`: "{missing} not found: PATH",
    "PATH: not valid {fmt}: ..." (on `parse_errors` or bytes that are not UTF-8) or
    "PATH: cannot read the {unreadable}: ..."."""
    path = Path(path)
    if not path.is_file():
        raise error(f"{missing} not found: {path}")
    try:
        return parse(path.read_text())
    except (*parse_errors, UnicodeDecodeError) as err:
        raise error(f"{path}: not valid {fmt}: {str(err).splitlines()[0]}") from None
    except OSError as err:
        raise error(f"{path}: cannot read the {unreadable}: {err.strerror}") from None
