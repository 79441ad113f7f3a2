"""Operator-facing help text: the module docstrings and option help of the commands cite
the seed papers (seed 000 eq. (34), seed 001 Tables I-II, ...) for the engineers who read
the code; the ``--help`` an operator reads carries none of that (issue 15: no paper jargon
in the operator's help; the citations stay in docs and docstrings)."""
from __future__ import annotations

import argparse
import re
import sys

_CITE = r"(?:as\s+)?seeds?\s+\d{3}\b"
_RULES = (
    # "(..., seed 001 sec. 3.4)" / "(...; seed 000 sec. 6)" -> "(...)"
    (re.compile(r"\s*[;,]\s*" + _CITE + r"[^();]*(?=\))"), ""),
    # "(structured light: seed 003 Table 1)" -> "(structured light)"
    (re.compile(r":\s*" + _CITE + r"[^();]*(?=\))"), ""),
    # "(seed 001 sec. 3.4)", "(as seed 000 Fig. 4)" -> ""
    (re.compile(r"\s*\(" + _CITE + r"[^()]*\)"), ""),
    # ", as seed 001 Tables I-II," -> ","
    (re.compile(r",\s+" + _CITE + r"\s+(?:Tables?|Figs?\.|eqs?\.|sec\.)\s*[\w.\-]+(?:-[\w.]+)?,"), ","),
    # "the four setups of seed 003 Table 1 (" -> "the four setups ("
    (re.compile(r"\s+of\s+" + _CITE + r"\s+(?:Tables?|Figs?\.)\s*[\w\-]+"), ""),
)


def plain(text: str | None) -> str | None:
    """``text`` without its citations of the seed papers."""
    if text is None:
        return None
    for rule, repl in _RULES:
        text = rule.sub(repl, text)
    return text


def plain_parser(parser: argparse.ArgumentParser) -> None:
    """Every description and option help of ``parser`` and its subcommands made plain,
    in place (argparse keeps them on its actions and subparsers)."""
    parser.description = plain(parser.description)
    for action in parser._actions:                       # argparse's own attribute, stable since 3.2
        action.help = plain(action.help) if isinstance(action.help, str) else action.help
        if isinstance(action, argparse._SubParsersAction):
            for choice in action._choices_actions:         # the command list's one-line helps
                choice.help = plain(choice.help) if isinstance(choice.help, str) else choice.help
            for sub in set(action.choices.values()):
                plain_parser(sub)


def fail(msg: str, code: int = 2) -> int:
    """``viper: <msg>`` on stderr -> ``code`` (default 2, bad input): how a command refuses."""
    print(f"viper: {msg}", file=sys.stderr)
    return code


MAX_SEED = 2**32 - 1


def seed_value(text: str) -> int:
    """argparse type of ``--seed``: an integer 0..2**32 - 1 (what numpy's and the simulator's
    generators take), else argparse's usage error naming the option (exit 2)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer 0..{MAX_SEED}, got {text!r}") from None
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"must be an integer 0..{MAX_SEED}, got {value}")
    return value
