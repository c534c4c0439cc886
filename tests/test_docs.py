"""The docs read as a reference: short sentences, and relative links that lead somewhere.

Checks ``README.md`` and every ``docs/**/*.md`` page for relative links to files that do not
exist, and ``README.md`` and ``docs/*.md`` (the reference pages) for sentences over
:data:`MAX_WORDS` words. Code blocks, tables, HTML comments, display maths and URLs are not
prose and are skipped.
"""

from __future__ import annotations

import re
from pathlib import Path
from urllib.parse import unquote

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
#: The longest sentence a reference page may hold, in words.
MAX_WORDS = 60

REFERENCE_PAGES = sorted([ROOT / "README.md", *DOCS.glob("*.md")])
ALL_PAGES = sorted([ROOT / "README.md", *DOCS.rglob("*.md")])

_FENCE = re.compile(r"^\s*(```|~~~)")
_LINK = re.compile(r"!?\[(?P<text>[^\]]*)\]\((?P<target>[^)\s]+)(?:\s+\"[^\"]*\")?\)")
_REF_DEF = re.compile(r"^\s*\[[^\]]+\]:\s*(?P<target>\S+)")
_URL = re.compile(r"(?:https?|ftp|mailto):\S+|www\.\S+")
_SENTENCE_END = re.compile(r"(?<=[.!?])[\"')\]*_]*\s+")
_LIST_ITEM = re.compile(r"^\s*(?:[-*+]|\d+[.)])\s+")
# A full stop after these does not end a sentence.
_ABBREVIATIONS = re.compile(
    r"(?:\b(?:e\.g|i\.e|cf|vs|etc|al|ed|approx|resp|[Ff]igs?|[Ee]qs?|[Ss]ecs?|[Nn]o)\.|\b[A-Z]\.)$"
)


def sentences(paragraph: str) -> list[str]:
    """The sentences of one paragraph (a stop after "e.g.", "Fig." or an initial ends none)."""
    pieces: list[str] = []
    for piece in _SENTENCE_END.split(paragraph):
        if pieces and _ABBREVIATIONS.search(pieces[-1]):
            pieces[-1] += " " + piece
        else:
            pieces.append(piece)
    return pieces


def _prose_lines(text: str) -> list[tuple[int, str]]:
    """``(line number, line)`` of the lines outside code blocks, HTML comments and maths."""
    lines: list[tuple[int, str]] = []
    fenced = comment = maths = False
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if _FENCE.match(line):
            fenced = not fenced
            continue
        if fenced:
            continue
        if comment or stripped.startswith("<!--"):
            comment = "-->" not in stripped
            continue
        if stripped == "$$":
            maths = not maths
            continue
        if maths:
            continue
        lines.append((number, line))
    return lines


def _paragraphs(text: str) -> list[tuple[int, str]]:
    """``(first line, text)`` of every prose paragraph or list item, tables and headings out."""
    blocks: list[tuple[int, str]] = []
    current: list[str] = []
    start = 0

    def close() -> None:
        if current:
            blocks.append((start, " ".join(current)))
            current.clear()

    for number, line in _prose_lines(text):
        stripped = line.strip()
        if not stripped or stripped.startswith(("|", "#", "![")):
            close()
            continue
        if _LIST_ITEM.match(line):
            close()
        if not current:
            start = number
        current.append(stripped)
    close()
    return blocks


def _name(path: Path) -> str:
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)


def _words(sentence: str) -> int:
    sentence = _LINK.sub(lambda m: m.group("text"), sentence)
    sentence = _URL.sub("URL", sentence)
    # An inline code span is one word, however long.
    sentence = re.sub(r"`[^`]*`", "CODE", sentence)
    return len(re.findall(r"\w[\w'.,/+-]*", sentence))


def long_sentences(path: Path) -> list[str]:
    """``file:line: N words: start of the sentence`` for each sentence over MAX_WORDS words."""
    found = []
    for number, paragraph in _paragraphs(path.read_text(encoding="utf-8")):
        for sentence in sentences(paragraph):
            count = _words(sentence)
            if count > MAX_WORDS:
                found.append(f"{_name(path)}:{number}: {count} words: {sentence[:80]}...")
    return found


def broken_links(path: Path) -> list[str]:
    """``file:line: target`` for each relative link to a file or folder that does not exist."""
    found = []
    for number, line in _prose_lines(path.read_text(encoding="utf-8")):
        line = re.sub(r"`[^`]*`", "", line)  # a link written inside code is not a link
        targets = [m.group("target") for m in _LINK.finditer(line)]
        targets += [m.group("target") for m in _REF_DEF.finditer(line)]
        for target in targets:
            if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
                continue  # a URL, or an anchor on the same page
            relative = unquote(target.split("#", 1)[0])
            if not (path.parent / relative).exists():
                found.append(f"{_name(path)}:{number}: {target}")
    return found


def test_the_checks_see_what_they_should() -> None:
    long = " ".join(["word"] * (MAX_WORDS + 1)) + "."
    ok = " ".join(["word"] * MAX_WORDS) + ". " + " ".join(["word"] * MAX_WORDS) + "."
    text = "\n".join(["# Title", "", ok, "", "```", long, "```", "", "| " + long + " |", ""])
    assert [_words(s) for _, p in _paragraphs(text) for s in sentences(p)] == [MAX_WORDS, MAX_WORDS]
    assert [_words(s) for _, p in _paragraphs(long) for s in sentences(p)] == [MAX_WORDS + 1]
    assert sentences("As in Fig. 5, e.g. here. Next one.") == [
        "As in Fig. 5, e.g. here.",
        "Next one.",
    ]
    assert _words("see [the page](https://example.org/a/b/c/d) and `a b c d e`") == 5


def test_the_link_check_finds_a_missing_file(tmp_path: Path) -> None:
    (tmp_path / "there.md").write_text("# There\n", encoding="utf-8")
    page = tmp_path / "page.md"
    page.write_text(
        "[ok](there.md#a) [gone](gone.md) ![img](img/x.png) [web](https://x.org/y.md)\n"
        "`[in code](nowhere.md)` [anchor](#here)\n\n```\n[fenced](nowhere.md)\n```\n",
        encoding="utf-8",
    )
    assert [line.split(": ", 1)[1] for line in broken_links(page)] == ["gone.md", "img/x.png"]


@pytest.mark.parametrize("path", REFERENCE_PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_sentences_are_short(path: Path) -> None:
    found = long_sentences(path)
    assert not found, f"sentences over {MAX_WORDS} words; split them:\n" + "\n".join(found)


@pytest.mark.parametrize("path", ALL_PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(path: Path) -> None:
    found = broken_links(path)
    assert not found, "relative links to files that do not exist:\n" + "\n".join(found)


_PYTHON_M = re.compile(r"python3?\s+-m\s+(?P<module>dexgrip(?:\.\w+)+)")


def stale_module_commands(text: str) -> list[str]:
    """``python -m dexgrip.X`` commands whose module has no ``__main__`` entry point."""
    stale = []
    for match in _PYTHON_M.finditer(text):
        parts = match["module"].split(".")
        path = ROOT / "src" / Path(*parts)
        source = path.with_suffix(".py") if path.with_suffix(".py").is_file() else None
        if source is None and (path / "__main__.py").is_file():
            continue
        if source is None or 'if __name__ == "__main__":' not in source.read_text(encoding="utf-8"):
            stale.append(match["module"])
    return stale


def test_the_module_command_check_sees_a_stale_one() -> None:
    text = "run `python -m dexgrip.cli.main run` or `python -m\ndexgrip.backends.can.safety`"
    assert stale_module_commands(text) == ["dexgrip.backends.can.safety"]


@pytest.mark.parametrize("path", REFERENCE_PAGES, ids=_name)
def test_module_commands_exist(path: Path) -> None:
    stale = stale_module_commands(path.read_text(encoding="utf-8"))
    assert not stale, f"{_name(path)}: no entry point in {stale}; use the dexgrip command"
