"""The documentation stays walkable: the README is short and keeps its two set-up commands, every
relative link in README.md and docs/**/*.md reaches a file (and a heading, for an #anchor), the
generated reference pages are what docs/reference/generate.py writes today, and mkdocs.yml's nav
holds exactly the docs pages. No network, no server: a few seconds."""

from __future__ import annotations

import importlib.util
import re
import unicodedata
from functools import cache
from pathlib import Path
from urllib.parse import unquote

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
README = ROOT / "README.md"
README_LIMIT = 10_240
DATA_DIRS = ("results", "robustness", "screenshots")
"""Folders of docs/ that hold data other tools write (figures, records, screenshots), not pages."""

SERVE = "pip install -e . && counterbalance serve"
TEST = "pip install -e '.[test]' && python -m pytest -q -n 2"


def _pages() -> list[Path]:
    return [README, *sorted(DOCS.rglob("*.md"))]


def _rel(path: Path, root: Path = ROOT) -> str:
    return str(path.relative_to(root))


# --- the README ---------------------------------------------------------------------------------

def test_the_readme_is_under_10_kb():
    size = README.stat().st_size
    assert size < README_LIMIT, f"README.md is {size} bytes (limit {README_LIMIT}): move detail into docs/"


def test_the_readme_keeps_the_two_setup_commands_and_ci_runs_the_second():
    lines = [line.strip() for line in README.read_text().splitlines()]
    assert SERVE in lines, f"README.md lost its first set-up command: {SERVE}"
    assert TEST in lines, f"README.md lost its test command: {TEST}"
    ci = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()]
    assert TEST in ci, ".ci/run no longer runs the README's test command"


# --- links --------------------------------------------------------------------------------------

_FENCE = re.compile(r"^\s*(```|~~~)")
_CODE_SPAN = re.compile(r"(`+)(?:(?!\1)(?:[^\n]|\n(?!\s*\n)))+?\1")  # within a paragraph
_LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
_HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")


def _prose_lines(text: str) -> list[tuple[int, str]]:
    """The lines outside fenced code blocks, numbered from 1."""
    out, fenced = [], False
    for n, line in enumerate(text.splitlines(), 1):
        if _FENCE.match(line):
            fenced = not fenced
            continue
        if not fenced:
            out.append((n, line))
    return out


def _links(path: Path) -> list[tuple[int, str]]:
    """(line, target) of every inline link and image outside code (a link may span lines)."""
    text = path.read_text()
    lines = [""] * (text.count("\n") + 1)
    for n, line in _prose_lines(text):
        lines[n - 1] = line
    prose = "\n".join(lines)  # fenced code blanked, line numbers kept
    # code spans blanked in place ([`run`](#a) stays a link: only its text is code)
    prose = _CODE_SPAN.sub(lambda m: re.sub(r"[^\n]", "x", m.group(0)), prose)
    return [(prose.count("\n", 0, m.start()) + 1, m.group(1)) for m in _LINK.finditer(prose)]


def _heading_text(raw: str) -> str:
    """A heading as rendered text: links reduced to their text, code and emphasis marks gone."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", raw)
    return re.sub(r"[`*]", "", text).strip()


def _github_slug(text: str) -> str:
    return re.sub(r"[^\w\- ]", "", text.lower()).replace(" ", "-")


def _mkdocs_slug(text: str) -> str:
    """Python-Markdown's toc slugify (what mkdocs makes a heading's id)."""
    value = unicodedata.normalize("NFKD", text).encode("ascii", "ignore").decode("ascii")
    value = re.sub(r"[^\w\s-]", "", value).strip().lower()
    return re.sub(r"[-\s]+", "-", value)


@cache
def _anchors(path: Path) -> frozenset[str]:
    """The ids a link may name in ``path``: those GitHub and mkdocs both give its headings."""
    github: dict[str, int] = {}
    both = set()
    for _, line in _prose_lines(path.read_text()):
        m = _HEADING.match(line)
        if not m:
            continue
        text = _heading_text(m.group(2))
        slug = _github_slug(text)
        seen = github.get(slug, 0)
        github[slug] = seen + 1
        gh = slug if not seen else f"{slug}-{seen}"
        if gh == _mkdocs_slug(text):  # a duplicate heading's id differs between the two: not linkable
            both.add(gh)
    return frozenset(both)


def _broken(path: Path, root: Path = ROOT) -> list[str]:
    """What is wrong with each link of ``path`` (a page under ``root``), one line each."""
    problems = []
    for n, target in _links(path):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I) or target.startswith("//"):
            continue  # http:, https:, mailto:: not checked (no network)
        file_part, _, anchor = target.partition("#")
        dest = (path.parent / unquote(file_part)).resolve() if file_part else path
        where = f"{_rel(path, root)}:{n}: {target}"
        if not dest.exists():
            problems.append(f"{where}: no such file")
        elif root not in dest.parents:
            problems.append(f"{where}: leaves the repository")
        elif anchor and dest.suffix == ".md" and unquote(anchor) not in _anchors(dest):
            problems.append(f"{where}: no heading with id #{anchor} in {_rel(dest, root)}")
    return problems


@pytest.mark.parametrize("page", _pages(), ids=_rel)
def test_every_relative_link_resolves(page):
    problems = _broken(page)
    assert not problems, "broken links:\n" + "\n".join(problems)


def test_the_link_checker_sees_links_and_skips_code(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("# A title\n\nSee [x](missing.md) and ![i](pic.png) and [t](#a-title).\n"
                    "Code `[no](link.md)` and `a span\nacross [no](lines.md)`,\n```\n[no](fenced.md)\n```\n"
                    "[a link\nacross lines](#nowhere)\n")
    assert _links(page) == [(3, "missing.md"), (3, "pic.png"), (3, "#a-title"), (9, "#nowhere")]
    problems = _broken(page, root=tmp_path)
    assert len(problems) == 3 and "missing.md" in problems[0] and "#nowhere" in problems[2]


# --- the generated reference --------------------------------------------------------------------

def _generator():
    spec = importlib.util.spec_from_file_location("docs_reference_generate", DOCS / "reference" / "generate.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("name", ["cli.md", "http.md"])
def test_the_generated_reference_is_up_to_date(name):
    generate = _generator()
    assert name in generate.PAGES
    path = DOCS / "reference" / name
    assert path.exists(), f"docs/reference/{name} is missing: run `python docs/reference/generate.py`"
    fresh = generate.PAGES[name]()
    assert path.read_text() == fresh, (f"docs/reference/{name} is out of date with the code: run "
                                       "`python docs/reference/generate.py` and commit the result")


def test_the_cli_reference_names_every_subcommand_and_flag():
    from app.cli import build_parser

    text = (DOCS / "reference" / "cli.md").read_text()
    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    for name, p in sub.choices.items():
        assert f"## counterbalance {name}\n" in text
        for action in p._actions:
            for flag in action.option_strings:
                if flag not in ("-h", "--help"):
                    assert f"`{flag}" in text or f", {flag}" in text, f"{name} {flag} missing"


# --- mkdocs.yml ---------------------------------------------------------------------------------

def test_the_mkdocs_nav_holds_exactly_the_docs_pages():
    config = ROOT / "mkdocs.yml"
    assert config.exists()
    text = config.read_text()
    assert re.search(r"^docs_dir:\s*docs\s*$", text, re.M)
    nav = text[text.index("\nnav:"):]
    listed = re.findall(r":\s*([\w./-]+\.md)\s*$", nav, re.M)
    missing = [p for p in listed if not (DOCS / p).is_file()]
    assert not missing, f"mkdocs.yml's nav names pages that do not exist: {missing}"
    assert len(listed) == len(set(listed)), "a page is in mkdocs.yml's nav twice"
    pages = {str(p.relative_to(DOCS)) for p in DOCS.rglob("*.md") if p.relative_to(DOCS).parts[0] not in DATA_DIRS}
    absent = sorted(pages - set(listed))
    assert not absent, f"docs pages missing from mkdocs.yml's nav: {absent}"
