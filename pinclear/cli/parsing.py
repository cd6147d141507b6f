"""Strict argparse value types, one-line parser errors and negative vector values."""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
from collections.abc import Sequence

from .._validate import NUMBER as _NUMBER

__all__ = ["OneLineParser", "attach_negative_values", "float_type", "int_type", "unrecognized_message"]


#: A decimal number as people type it: ``3``, ``-0.2``, ``.5``, ``1e-3`` (no ``_``, no hex).
#: A token that is a value, not an option, even though it starts with ``-``.
_NEGATIVE_VALUE = re.compile(r"-(?:\d|\.\d|inf\b|nan\b)[0-9eE.,+\-\s]*|-(?:inf|nan)", re.IGNORECASE)


def int_type(minimum: int | None = None, unit: str = ""):
    """An argparse ``type`` for integers (``100000``, ``1e6`` when integral) >= ``minimum``."""

    def parse(text: str) -> int:
        t = text.strip()
        bad = f"{text!r} is not an integer" + (f" >= {minimum}" if minimum is not None else "")
        if not _NUMBER.fullmatch(t):
            raise argparse.ArgumentTypeError(bad)
        v = float(t)
        if not math.isfinite(v) or v != int(v) or ("." in t and "e" not in t.lower()):
            raise argparse.ArgumentTypeError(bad)
        value = int(t) if re.fullmatch(r"[+-]?\d+", t) else int(v)
        if minimum is not None and value < minimum:
            raise argparse.ArgumentTypeError(bad)
        return value

    parse.__name__ = "integer"
    return parse


def float_type(*, positive: bool = False, nonnegative: bool = False, below_one: bool = False):
    """An argparse ``type`` for finite floats, optionally ``> 0``, ``>= 0`` or ``< 1``."""

    def parse(text: str) -> float:
        t = text.strip()
        need = "a finite number"
        if positive:
            need += " > 0"
        elif nonnegative:
            need += " >= 0"
        if below_one:
            need += " and < 1"
        if not _NUMBER.fullmatch(t):
            raise argparse.ArgumentTypeError(f"{text!r} is not {need}")
        v = float(t)
        if (
            not math.isfinite(v)
            or (positive and not v > 0)
            or (nonnegative and not v >= 0)
            or (below_one and not v < 1)
        ):
            raise argparse.ArgumentTypeError(f"{text!r} is not {need}")
        return v

    parse.__name__ = "number"
    return parse


def terminal_columns() -> int:
    """The terminal's width as ``shutil.get_terminal_size`` gives it (``$COLUMNS``, then
    standard output's terminal, else 80), without importing ``shutil`` (and its
    compression modules) on every run as argparse's formatter does."""
    try:
        columns = int(os.environ["COLUMNS"])
    except (KeyError, ValueError):
        columns = 0
    if columns <= 0:
        try:
            columns = os.get_terminal_size(sys.__stdout__.fileno()).columns  # type: ignore[union-attr]
        except (AttributeError, ValueError, OSError):
            columns = 0
    return columns or 80


class OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line plus ``see pinclear CMD --help``
    (exit status 2), not the usage block; an unknown option is reported by the subcommand
    it was given to, with the closest of its options (``did you mean --e-max?``)."""

    def error(self, message: str):  # noqa: D401 - argparse API
        message = " ".join(str(message).split())
        choice = re.search(r"invalid choice: '([^']*)' \(choose from ([^)]*)\)", message)
        if choice:
            from ..errors import did_you_mean

            valid = re.findall(r"'([^']*)'", choice.group(2))
            hint = did_you_mean(choice.group(1), valid).strip()
            message += f" ({hint})" if hint else ""
        self.exit(2, f"{self.prog}: error: {message}; see {self.prog} --help\n")

    def _get_formatter(self):  # argparse API: the width argparse would measure, given
        return self.formatter_class(prog=self.prog, width=terminal_columns() - 2)

    def parse_args(self, args=None, namespace=None):
        ns, extras = self.parse_known_args(args, namespace)
        if extras:
            target = _subparser_of(self, ns) or self
            target.error(unrecognized_message(target, extras))
        return ns


def _subparser_of(parser: argparse.ArgumentParser, ns: argparse.Namespace) -> argparse.ArgumentParser | None:
    """The subcommand parser ``ns`` was parsed by (None: no subcommand)."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            chosen = getattr(ns, action.dest or "", None)
            if chosen in action.choices:
                return action.choices[chosen]
    return None


def unrecognized_message(parser: argparse.ArgumentParser, extras: Sequence[str]) -> str:
    """``unrecognized arguments: --emax 1e-3 (did you mean --e-max?)``: the closest of
    ``parser``'s long options to every unknown option (difflib)."""
    import difflib

    options = [s for a in parser._actions for s in a.option_strings if s.startswith("--")]
    hints = []
    for token in extras:
        if not token.startswith("-") or _NEGATIVE_VALUE.fullmatch(token):
            continue
        flag = token.split("=", 1)[0]
        spelled = "--" + flag.lstrip("-")
        close = difflib.get_close_matches(spelled, options, n=2, cutoff=0.7) if len(spelled) > 4 else []
        if close:
            hints.append(f"{flag}: did you mean {' or '.join(close)}?")
    text = "unrecognized arguments: " + " ".join(extras)
    return text + (f" ({'; '.join(hints)})" if hints else "")


def _value_options(parser: argparse.ArgumentParser, argv: list[str]) -> set[str]:
    """Option strings taking exactly one value, of ``parser`` and of the subcommand in ``argv``."""
    parsers = [parser]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for token in argv:
                if token in action.choices:
                    parsers.append(action.choices[token])
                    break
    out: set[str] = set()
    for p in parsers:
        for action in p._actions:
            if action.option_strings and action.nargs is None and isinstance(action, argparse._StoreAction):
                out.update(s for s in action.option_strings if s.startswith("--"))
    return out


def attach_negative_values(parser: argparse.ArgumentParser, argv: Sequence[str]) -> list[str]:
    """``["--q", "-0.2,-1.2"]`` -> ``["--q=-0.2,-1.2"]`` for every option taking one value.

    argparse reads a token starting with ``-`` as an option, so ``--q -0.2,-1.2`` would fail
    with "expected one argument"; joint values and box corners are negative half the
    time. A token that reads as a number or a list of numbers right after such an option
    is attached to it with ``=``; the parser and its ``--help`` are unchanged.
    """
    argv = list(argv)
    takes_value = _value_options(parser, argv)
    out: list[str] = []
    k = 0
    while k < len(argv):
        token = argv[k]
        if token == "--":
            out.extend(argv[k:])
            break
        nxt = argv[k + 1] if k + 1 < len(argv) else None
        if token in takes_value and nxt is not None and _NEGATIVE_VALUE.fullmatch(nxt):
            out.append(f"{token}={nxt}")
            k += 2
            continue
        out.append(token)
        k += 1
    return out
