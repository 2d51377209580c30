"""The README and docs/ lead a reader through a fresh clone without a dead link."""

from __future__ import annotations

import glob
import os
import re

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DOCS = [os.path.join(REPO, "README.md"), *sorted(glob.glob(os.path.join(REPO, "docs", "*.md")))]
#: [text](target) and [text]: target; the target up to white space or the closing parenthesis.
INLINE_LINK = re.compile(r"\[[^\]]*\]\(\s*<?([^)\s>]+)")
REFERENCE_LINK = re.compile(r"^\s*\[[^\]]+\]:\s*(\S+)", re.MULTILINE)
EXTERNAL = re.compile(r"^[a-z][a-z0-9+.-]*:", re.IGNORECASE)  # https:, mailto:, ...
#: Fenced blocks, inline code and display math hold no links (and may hold brackets).
NOT_PROSE = re.compile(r"```.*?```|`[^`\n]*`|\$\$.*?\$\$", re.DOTALL)


def links(path: str) -> list[str]:
    with open(path, encoding="utf-8") as fh:
        text = NOT_PROSE.sub("", fh.read())
    return INLINE_LINK.findall(text) + REFERENCE_LINK.findall(text)


def anchors(path: str) -> set[str]:
    """GitHub's heading anchors: lower case, punctuation dropped, spaces to hyphens."""
    with open(path, encoding="utf-8") as fh:
        text = re.sub(r"```.*?```", "", fh.read(), flags=re.DOTALL)
    heads = re.findall(r"^#{1,6}\s+(.*?)\s*#*\s*$", text, re.MULTILINE)
    return {re.sub(r"[^\w\- ]", "", h.strip().lower()).replace(" ", "-") for h in heads}


def test_the_docs_exist():
    names = {os.path.relpath(p, REPO) for p in DOCS}
    assert {"README.md", os.path.join("docs", "paper.md"), os.path.join("docs", "architecture.md")} <= names


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: os.path.relpath(p, REPO))
def test_no_path_leaves_the_repository(doc):
    with open(doc, encoding="utf-8") as fh:
        text = fh.read()
    assert "../" not in text, f"{doc}: '../' points outside the file's folder"


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: os.path.relpath(p, REPO))
def test_every_relative_link_resolves_inside_the_repository(doc):
    found = links(doc)
    for target in found:
        if EXTERNAL.match(target):
            continue
        path, _, anchor = target.partition("#")
        dest = os.path.normpath(os.path.join(os.path.dirname(doc), path)) if path else doc
        assert not target.startswith("../"), f"{doc}: {target}"
        assert os.path.commonpath([dest, REPO]) == REPO, f"{doc}: {target} leaves the repository"
        assert os.path.exists(dest), f"{doc}: {target} does not exist"
        if anchor and dest.endswith(".md"):
            assert anchor in anchors(dest), f"{doc}: no heading for #{anchor} in {os.path.relpath(dest, REPO)}"


def test_the_readme_links_into_docs():
    targets = links(DOCS[0])
    assert any(t.startswith("docs/paper.md") for t in targets)
    assert any(t.startswith("docs/architecture.md") for t in targets)


def test_the_trust_note_stands_beside_evaluate_run():
    with open(DOCS[0], encoding="utf-8") as fh:
        text = fh.read()
    note = text.index("Load only runs you trust")
    assert 0 < note - text.index("jerkadm evaluate --run") < 1500
    assert "pickle" in text[note : note + 600] and "listening port" in text
