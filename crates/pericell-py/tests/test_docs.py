"""The Python examples of the book run: every ```python block of a page, in
order, in one namespace per page (like a doctest session), in an empty
working folder. ```python,ignore blocks (a cluster, a long sampler) are
skipped; a page's blocks must each finish in seconds."""

import os
import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[3]
BOOK = ROOT / "docs" / "src"
BLOCK = re.compile(r"^```python\n(.*?)^```", re.S | re.M)


def pages_with_python():
    return sorted(p for p in BOOK.rglob("*.md") if BLOCK.search(p.read_text()))


def test_the_book_has_python_examples():
    assert len(pages_with_python()) >= 2


@pytest.mark.parametrize("page", pages_with_python(), ids=lambda p: str(p.relative_to(BOOK)))
def test_python_examples_of_the_book_run(page, tmp_path, monkeypatch):
    pytest.importorskip("numpy")
    text = page.read_text()
    if "import grainlearning" in text or "from grainlearning" in text:
        pytest.importorskip("grainlearning")
    monkeypatch.chdir(tmp_path)
    namespace = {"__name__": "__book__"}
    for k, match in enumerate(BLOCK.finditer(text)):
        line = text[: match.start()].count("\n") + 2
        code = compile(match.group(1), f"{page.relative_to(BOOK)}:{line}", "exec")
        exec(code, namespace)
