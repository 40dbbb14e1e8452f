"""The docs stay true: the Python API page's examples run, the CLI reference is what the commands say, the
README is an entry page, and every page the README links to exists."""

from __future__ import annotations

import doctest
import os
import re

import pytest
from helpers import ROOT

from armcli.cli.reference import cli_reference

DOCS = ROOT / "docs"


def test_the_python_api_examples_run(monkeypatch):
    monkeypatch.chdir(ROOT)  # the examples name studies/pilot from the checkout
    failures, tried = doctest.testfile(
        str(DOCS / "python-api.md"), module_relative=False, optionflags=doctest.ELLIPSIS, verbose=False
    )
    assert tried > 10 and failures == 0


def test_the_cli_reference_is_current():
    assert (DOCS / "cli-reference.md").read_text(encoding="utf-8") == cli_reference(), (
        "docs/cli-reference.md is stale: run make docs"
    )


def test_the_cli_reference_check_can_fail(tmp_path):
    """A command whose help changed makes the page stale: the comparison above would fail."""
    from armcli.cli import options

    page = cli_reference()
    original = options.app.info.help
    try:
        options.app.info.help = "A help text the page does not have."
        assert cli_reference() != page
    finally:
        options.app.info.help = original
    assert cli_reference() == page


def test_the_readme_is_an_entry_page():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(readme.encode("utf-8")) <= 12 * 1024
    assert readme.splitlines()[3].startswith("make demo") and readme.splitlines()[4].startswith("make test")


def broken_links(path) -> list[str]:
    """The local links of a markdown page whose target does not exist (code spans hold no links)."""
    text = re.sub(r"`[^`\n]*`", "", path.read_text(encoding="utf-8"))
    targets = re.findall(r"\]\(([^)#:]+)(?:#[^)]*)?\)", text)
    return [target for target in targets if not (path.parent / target).exists()]


@pytest.mark.parametrize(
    "page", ["README.md", "CONTRIBUTING.md", *sorted(p for p in os.listdir(DOCS) if p.endswith(".md"))]
)
def test_every_link_to_a_page_resolves(page):
    path = ROOT / page if (ROOT / page).exists() else DOCS / page
    assert broken_links(path) == []


def test_the_link_check_can_fail(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("[there](there.md) and [here](page.md#top) and [web](https://example.org), `](`, (`x`)\n")
    assert broken_links(page) == ["there.md"]
