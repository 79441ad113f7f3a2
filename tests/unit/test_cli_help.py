"""The operator's --help carries no citations of the seed papers (issue 15); the docstrings
behind it still do, and plain() removes only the citation."""
from __future__ import annotations

import re

import pytest

from controller.cli.main import build_parser
from controller.cli.text import plain

CITATION = re.compile(r"seeds?\s+\d{3}|\beqs?\.\s*\(?\d|\bTables?\s+[0-9IV]|\bFig\.\s*\d", re.I)


def _parsers():
    parser = build_parser()
    yield "viper", parser
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    yield from sub.choices.items()


@pytest.mark.parametrize("name,parser", list(_parsers()), ids=lambda v: v if isinstance(v, str) else "")
def test_help_has_no_paper_citations(name, parser):
    text = parser.format_help()
    assert not CITATION.search(text), (name, CITATION.search(text).group(0))


def test_the_docstrings_keep_their_citations():
    import controller.cli.aspect as aspect
    assert "seed 001" in aspect.__doc__


@pytest.mark.parametrize("src,want", [
    ("groups of the part's aspect graph, seed 001 sec. 3.4)", "groups of the part's aspect graph)"),
    ("P against dL per entity (as seed 000 Fig. 4), paper vs default", "P against dL per entity, paper vs default"),
    ("sensor setup (structured light: seed 003 Table 1)", "sensor setup (structured light)"),
    ("with the entities visible from each, as seed 001 Tables I-II, the adjacency",
     "with the entities visible from each, the adjacency"),
    ("Computes the four setups of seed 003 Table 1 (existing, ...)", "Computes the four setups (existing, ...)"),
    ("no citation here (see docs)", "no citation here (see docs)"),
])
def test_plain_removes_only_the_citation(src, want):
    assert plain(src) == want


@pytest.mark.parametrize("command", ["run", "plan"])
@pytest.mark.parametrize("seed", ["-5", "4294967296", "x"])
def test_a_bad_seed_is_a_usage_error_naming_the_option(command, seed, capsys):
    from controller.cli.main import main

    with pytest.raises(SystemExit) as e:
        main([command, "config/recipes/stepped_block.yaml", "--seed", seed])
    assert e.value.code == 2
    assert "argument --seed: must be an integer 0..4294967295" in capsys.readouterr().err
