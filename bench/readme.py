"""README.md's generated sections: the text between `<!-- NAME:start -->` and
`<!-- NAME:end -->`, which the bench scripts write and nothing else touches."""

from __future__ import annotations

from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def markers(name: str) -> tuple[str, str]:
    """The start and end markers of README's section `name`."""
    return f"<!-- {name}:start -->", f"<!-- {name}:end -->"


def write_section(name: str, block: str, readme: Path = README) -> None:
    """Replace README's section `name`, markers included, by `block` (which begins and ends
    with them). Exits in one line, writing nothing, unless the file has one ordered pair."""
    start, end = markers(name)
    text = readme.read_text()
    if text.count(start) != 1 or text.count(end) != 1 or text.index(start) > text.index(end):
        raise SystemExit(f"{readme}: expected one {start} ... {end} pair to write into")
    head, rest = text.split(start, 1)
    readme.write_text(head + block + rest.split(end, 1)[1])
