"""Every reference to a document resolves inside the repository.

Code, docs, notebooks, scripts, results/*.md and the CLI's help cite the design page as
"DESIGN §N" and the reference notes as "reference notes §N" (docs/design.md, docs/reference.md),
and name Markdown files by path. Each cited section must be a heading of its page, each named
.md file must exist, and nothing may point outside the repository (a planning folder beside
it, an absolute path of some machine).
"""

import argparse
import re
from pathlib import Path

import pytest

from walknet_jax import cli

ROOT = Path(__file__).resolve().parent.parent
DOCS = {"DESIGN": ROOT / "docs" / "design.md", "reference notes": ROOT / "docs" / "reference.md"}
SKIP_DIRS = {".git", ".venv", "venv", "site", "build", "dist", "_scratch", "node_modules"}
SUFFIXES = {".py", ".md", ".sh", ".toml", ".yml", ".xml", ".txt", ".cfg"}
NUM = r"(?:\d+(?:\.\d+)*|[A-Z]\b)"  # '4.3', '6', 'A'
#: "DESIGN §4.2–4.3", "DESIGN §6, §7", "reference notes §A, §6", "reference notes\n    # §1.4",
#: "DESIGN 4.4" (no §, a dotted number).
CITATION = re.compile(
    rf"(DESIGN|[Rr]eference notes)(?:\.md)?[\s#]*(§\s*{NUM}|\d+(?:\.\d+)+)"
    rf"((?:\s*(?:,|and|or)\s*§\s*{NUM}|\s*[–-]\s*§?\s*{NUM})*)"
)
BARE = re.compile(rf"§\s*({NUM})")
RANGE_END = re.compile(rf"[–-]\s*§?\s*({NUM})")
MD_PATH = re.compile(r"(?<![\w$/.{}-])((?:\.\./|\./)?[\w][\w./-]*\.md)\b")
OUTSIDE = re.compile(r"(?:\.\./)+shared/|/work/(?:shared|notes|main)")


def headings(page: Path) -> set[str]:
    """Section numbers of a page's headings: '## 4.3 PEP …' → '4.3'; '## A. cognitive…' → 'A'."""
    out = set()
    for line in page.read_text().splitlines():
        m = re.match(r"#{1,6}\s+(\d+(?:\.\d+)*|[A-Z])[.\s]", line)
        if m:
            out.add(m.group(1))
    return out


SECTIONS = {name: headings(page) for name, page in DOCS.items()}


def repo_files() -> list[Path]:
    files = []
    for path in ROOT.rglob("*"):
        rel = path.relative_to(ROOT)
        if set(rel.parts) & SKIP_DIRS or not path.is_file() or path.suffix not in SUFFIXES:
            continue
        if rel.parts[0] == "results" and path.suffix != ".md":
            continue  # results/: the Markdown reports only (not logs, tables, JSON)
        if path == Path(__file__).resolve():
            continue  # this file's examples of bad references
        files.append(path)
    return files


def cli_help() -> str:
    parts = []

    def walk(parser):
        parts.append(parser.format_help())
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for sub in action.choices.values():
                    walk(sub)

    walk(cli.build_parser())
    return "\n".join(parts)


def numbers(head: str, tail: str) -> list[str]:
    """Section numbers of one citation: its first (``head``) and those listed after it."""
    first = [m.group(1) for m in BARE.finditer(head)] or [head.strip()]
    return first + [m.group(1) for m in BARE.finditer(tail)] + RANGE_END.findall(tail)


def problems(name: str, text: str, own: str | None = None) -> list[str]:
    """Unresolved citations in ``text`` (``own``: the page the text is, for bare '§N')."""
    found, cited = [], []
    for m in CITATION.finditer(text):
        doc = "DESIGN" if m.group(1) == "DESIGN" else "reference notes"
        for number in dict.fromkeys(numbers(m.group(2), m.group(3))):
            if number not in SECTIONS[doc]:
                found.append(f"{name}: '{doc} §{number}' is not a section of {DOCS[doc].name}")
        cited.append(m.span())
    for m in BARE.finditer(text):
        if any(a <= m.start() < b for a, b in cited):
            continue
        pages = [own] if own else list(DOCS)
        if not any(m.group(1) in SECTIONS[p] for p in pages):
            found.append(f"{name}: '§{m.group(1)}' is a section of none of {pages}")
    return found


def path_problems(path: Path, text: str) -> list[str]:
    rel = path.relative_to(ROOT)
    found = [
        f"{rel}: points outside the repository: {m.group(0)!r}" for m in OUTSIDE.finditer(text)
    ]
    for m in MD_PATH.finditer(text):
        target = m.group(1)
        if path.suffix != ".md" and "/" not in target:
            continue  # a bare file name in code is usually a file the code writes
        if target.startswith("API/"):
            continue  # the API pages are generated at build time (docs/gen_api.py)
        bases = [path.parent, ROOT, ROOT / "walknet_jax", ROOT / "docs"]
        if not any((base / target).exists() for base in bases):
            found.append(f"{rel}: names {target!r}, which is not in the repository")
    return found


def test_both_pages_exist_and_have_the_cited_sections():
    assert {"3", "4", "4.1", "4.2", "4.3", "4.4", "5", "6", "6.1", "7", "8", "9"} <= SECTIONS[
        "DESIGN"
    ]
    assert {"A", "1.2", "1.3", "1.4", "1.5", "1.7", "1.9", "1.11", "6"} <= SECTIONS[
        "reference notes"
    ]


def test_the_checker_catches_bad_references():
    assert problems("x", "see DESIGN §4.3 and reference notes §1.4, §6") == []
    assert problems("x", "(DESIGN §4.2–4.3)") == []
    assert problems("x", "reference notes\n    # §1.4): rule 1") == []
    assert len(problems("x", "DESIGN §12 and reference notes §1.40")) == 2
    assert len(problems("x", "DESIGN §6, §11")) == 1
    assert len(problems("x", "a bare §3.14 here")) == 1
    here = ROOT / "docs" / "x.md"
    assert path_problems(here, "see `../shared/reference/notes.md`")  # outside, and missing
    assert path_problems(here, "see [this](nowhere.md)")
    assert not path_problems(here, "see [design](design.md) and `results/benchmarks.md`")


@pytest.mark.parametrize("path", repo_files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_file_references_resolve(path):
    text = path.read_text(errors="replace")
    own = next((doc for doc, page in DOCS.items() if page == path), None)
    rel = str(path.relative_to(ROOT))
    assert problems(rel, text, own) + path_problems(path, text) == []


def test_cli_help_references_resolve():
    assert problems("walknet --help", cli_help()) == []
