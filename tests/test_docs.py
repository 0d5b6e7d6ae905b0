"""The repository documents itself: code, tests and README cite only `docs/`, and every citation resolves.

A citation names a file, `docs/decisions.md`, and optionally one of its headings in double quotes
right after it: `docs/decisions.md "Seeds"` (a comma may come between: `docs/decisions.md, "Seeds"`).
A Markdown link may name a heading by its anchor instead: `docs/decisions.md#seeds`, or between
the docs themselves `(decisions.md#seeds)`. Comments wrap, so a citation may run over a line break.
"""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
SCANNED_DIRS = ("igx", "environments", "tests")
SCANNED_FILES = ("README.md", "pyproject.toml")
TEXT_SUFFIXES = {".py", ".md", ".toml", ".json", ".txt", ".cfg", ".ini", ".yaml", ".yml"}
THIS_FILE = Path(__file__).resolve()

# Documents that live outside the repository (a user who clones igx never gets them).
OUTSIDE = ("shared/spec", "shared/design", "../shared", "original-implementation.md", "vizdoom-recipe.md",
           "paper-claims.md")
# The design documents' bare names, without the `docs/` that would make them the repository's.
BARE_NAME = re.compile(r"(?<![\w/.-])(decisions|architecture|conventions)\.md")

CITATION = re.compile(r'docs/([\w.-]+\.md)(?:#([\w-]+))?`?(?:,?[ \t]*"([^"\n]+)")?')
LINK_BETWEEN_DOCS = re.compile(r"\]\(([\w.-]+\.md)?(?:#([\w-]+))?\)")
HEADING = re.compile(r"^#{1,6}[ \t]+(.+?)[ \t#]*$")
# A line break inside a comment or a docstring: the next line's indentation and its '#', if any.
WRAP = re.compile(r"[ \t]*\n[ \t]*(?:#[ \t]*)?")


def scanned_files() -> list[Path]:
    files = [ROOT / name for name in SCANNED_FILES if (ROOT / name).exists()]
    for directory in SCANNED_DIRS:
        for path in sorted((ROOT / directory).rglob("*")):
            parts = set(path.relative_to(ROOT).parts)
            if path.is_file() and path.suffix in TEXT_SUFFIXES and "__pycache__" not in parts \
                    and not any(p.endswith(".egg-info") or p.startswith(".") for p in parts):
                files.append(path)
    return [path for path in files if path.resolve() != THIS_FILE]


def headings(markdown: str) -> list[str]:
    """Every heading's text, code blocks left out."""
    found, fenced = [], False
    for line in markdown.splitlines():
        if line.lstrip().startswith("```"):
            fenced = not fenced
        elif not fenced and (match := HEADING.match(line)):
            found.append(match.group(1).strip())
    return found


def anchor(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def broken_citations(text: str, docs: dict[str, str]) -> list[str]:
    """What in `text` cites a missing docs file, heading or anchor; `docs` maps file name -> text."""
    problems = []
    joined = WRAP.sub(" ", text)
    for match in CITATION.finditer(joined):
        name, link, quoted = match.groups()
        if name not in docs:
            problems.append(f"docs/{name} does not exist")
            continue
        titles = headings(docs[name])
        if quoted is not None and " ".join(quoted.split()) not in titles:
            problems.append(f'docs/{name} has no heading "{quoted}"')
        if link is not None and link not in {anchor(t) for t in titles}:
            problems.append(f"docs/{name} has no heading with the anchor #{link}")
    return problems


def broken_links_between_docs(text: str, docs: dict[str, str], here: str) -> list[str]:
    """What in `text` (the doc called `here`) links a missing doc or heading: (name.md#anchor), (#anchor)."""
    problems = []
    for name, link in LINK_BETWEEN_DOCS.findall(text):
        name = name or here
        if name not in docs:
            problems.append(f"({name}) does not exist in docs/")
        elif link and link not in {anchor(t) for t in headings(docs[name])}:
            problems.append(f"({name}#{link}) names no heading of {name}")
    return problems


def repository_docs() -> dict[str, str]:
    return {path.name: path.read_text(encoding="utf-8") for path in sorted(DOCS.glob("*.md"))}


def test_nothing_cites_documents_outside_the_repository():
    found = []
    for path in scanned_files() + sorted(DOCS.glob("*.md")):
        in_docs = path.parent == DOCS  # the docs link each other by bare name: (decisions.md#seeds)
        for number, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
            named = [text for text in OUTSIDE if text in line] + ([] if in_docs else BARE_NAME.findall(line))
            if named:
                found.append(f"{path.relative_to(ROOT)}:{number}: {', '.join(named)}")
    assert not found, "cite docs/ instead:\n" + "\n".join(found)


def test_every_citation_of_the_docs_names_a_file_and_heading_that_exist():
    docs = repository_docs()
    assert {"design.md", "decisions.md", "reference.md"} <= set(docs)
    found, cited = [], 0
    for path in scanned_files():
        text = path.read_text(encoding="utf-8", errors="replace")
        cited += len(CITATION.findall(WRAP.sub(" ", text)))
        found += [f"{path.relative_to(ROOT)}: {problem}" for problem in broken_citations(text, docs)]
    assert not found, "\n".join(found)
    assert cited >= 40  # the code does cite the docs: a pattern that matched nothing would pass vacuously


def test_links_between_the_docs_resolve():
    docs = repository_docs()
    found = [f"docs/{name}: {problem}" for name, text in docs.items()
             for problem in broken_links_between_docs(text, docs, name)]
    assert not found, "\n".join(found)


def test_a_broken_citation_is_caught():
    docs = {"decisions.md": "# Title\n\n## Seeds\n\ntext\n```\n## Not a heading\n```\n"}
    good = ('# docs/decisions.md "Seeds", docs/decisions.md, "Seeds", `docs/decisions.md` "Seeds",\n'
            "# docs/decisions.md#seeds and a wrapped docs/decisions.md\n    # \"Seeds\"")
    assert broken_citations(good, docs) == []
    assert broken_citations('see docs/decisions.md "Seed"', docs) == ['docs/decisions.md has no heading "Seed"']
    assert broken_citations('docs/decisions.md "Not a heading"', docs) != []
    assert broken_citations("docs/decisions.md#seed", docs) != []
    assert broken_citations("docs/missing.md", docs) == ["docs/missing.md does not exist"]
    assert broken_links_between_docs("[x](decisions.md#seeds) [y](decisions.md#no) [z](#seeds)", docs,
                                     "decisions.md") == ["(decisions.md#no) names no heading of decisions.md"]
    assert broken_links_between_docs("[z](#seed)", docs, "decisions.md") != []
    assert anchor("ELF's explorer can collapse: the algorithm, not igx") == "elfs-explorer-can-collapse-the-algorithm-not-igx"
    assert BARE_NAME.findall("(decisions.md) docs/decisions.md architecture.md") == ["decisions", "architecture"]
