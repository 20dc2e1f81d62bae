"""The docs cannot rot: docs/python.md's examples run, docs/cli.md names every
subcommand and option the parser has, every relative link in the docs resolves, and
nothing a user reads points outside the repository."""
from __future__ import annotations

import argparse
import os
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


def _user_texts() -> list[Path]:
    """Everything a user reads: README, top-level texts, docs, models, examples, code."""
    out = [ROOT / n for n in ("README.md", "CONTRIBUTING.md", "CHANGELOG.md")
           if (ROOT / n).exists()]
    for folder, pattern in ((DOCS, "*.md"), (ROOT / "models", "*"),
                            (ROOT / "examples", "*.py"), (ROOT / "vcrw_mj", "*.py"),
                            (ROOT / "reference_solver", "*.py"),
                            (ROOT / "benchmarks", "*.py")):
        out += [p for p in folder.rglob(pattern) if p.is_file() and p.suffix != ".png"]
    return out


def test_python_md_examples_run(tmp_path, monkeypatch):
    blocks = re.findall(r"```python\n(.*?)```", (DOCS / "python.md").read_text(), re.S)
    assert len(blocks) >= 8
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    for i, block in enumerate(blocks):
        exec(compile(block, f"docs/python.md block {i + 1}", "exec"), namespace)
    assert (tmp_path / "walk.mcap").is_file() and (tmp_path / "sweep.csv").is_file()


def _parser_options():
    from vcrw_mj.cli.parser import build_parser
    top = build_parser()
    sub = next(a for a in top._actions if isinstance(a, argparse._SubParsersAction))
    for name, parser in sub.choices.items():
        opts = [s for a in parser._actions for s in a.option_strings
                if s.startswith("--") and s != "--help"]
        yield name, opts


def test_cli_md_names_every_subcommand_and_option():
    text = (DOCS / "cli.md").read_text()
    missing = []
    for name, opts in _parser_options():
        if f"## vcrw {name}" not in text:
            missing.append(f"section 'vcrw {name}'")
        missing += [f"{name} {o}" for o in opts if o not in text]
    assert "--version" in text
    assert not missing, "docs/cli.md lacks: " + ", ".join(missing)


def test_model_md_lists_every_failure_reason():
    """The failure table of docs/model.md is the list both engines report from."""
    from reference_solver.records import FAILURE_REASONS
    rows = set(re.findall(r"^\| `(\w+)` \|", (DOCS / "model.md").read_text(), re.M))
    assert set(FAILURE_REASONS) <= rows, sorted(set(FAILURE_REASONS) - rows)


def test_no_user_text_points_outside_the_repository():
    bad = []
    for path in _user_texts():
        text = path.read_text(errors="replace")
        if re.search(r"(\.\./)?\bshared/(MODEL|CLI|STYLE|paper)", text) or \
                re.search(r"(?<![\w/.])(MODEL|CLI|STYLE)\.md", text):
            bad.append(str(path.relative_to(ROOT)))
    assert not bad, "points to files outside the repository: " + ", ".join(bad)


def _links(path: Path):
    for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", path.read_text()):
        if not re.match(r"[a-z]+://", target):
            yield target


@pytest.mark.parametrize("doc", sorted(p.relative_to(ROOT).as_posix() for p in
                                       [ROOT / "README.md", *DOCS.glob("*.md"),
                                        *(ROOT / "models").glob("*.md")]))
def test_relative_links_resolve(doc):
    path = ROOT / doc
    broken = [t for t in _links(path) if not (path.parent / t).exists()]
    assert not broken, f"{doc}: broken links {broken}"


def test_the_link_checker_sees_a_broken_link(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("see [this](missing.md) and [that](https://example.org/x.md)\n")
    assert list(_links(page)) == ["missing.md"]
    assert not os.path.exists(tmp_path / "missing.md")


def test_version_defined_once_and_printed(capsys):
    from vcrw_mj.cli import main
    from vcrw_mj.version import __version__
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    assert capsys.readouterr().out.strip() == f"vcrw {__version__}"
    cff = (ROOT / "CITATION.cff").read_text()
    assert re.search(rf"^version: {re.escape(__version__)}$", cff, re.M)
    assert f"## {__version__} " in (ROOT / "CHANGELOG.md").read_text()
    assert "Apache License" in (ROOT / "LICENSE").read_text()
    from importlib.metadata import version
    assert version("vcrw") == __version__
