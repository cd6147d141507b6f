"""The ``pinclear`` command line: ``pf``, ``gri``, ``sweep``, ``view``, ``paper``.

Each subcommand lives in its own module with ``add_parser(subparsers)`` and
``run(args) -> int``; ``main(argv=None)`` can be called from tests. Every
:class:`~pinclear.errors.PinclearError` becomes a one-line message on stderr and exit
status 2, never a traceback. Library messages speak of the Python API's parameters
(``force=True``, ``out="d"``); :func:`cli_message` turns them into the command line's
flags through one table, :data:`LIBRARY_TO_CLI`.
"""

from __future__ import annotations

import argparse
import importlib
import re
import sys
from collections.abc import Sequence

from ..errors import PinclearError

__all__ = ["LIBRARY_TO_CLI", "SUBCOMMANDS", "build_parser", "cli_message", "main"]

#: Subcommand name -> module (in this package), in the order ``--help`` lists them.
SUBCOMMANDS: dict[str, str] = {
    "pf": "pf",
    "gri": "gri",
    "sweep": "sweep",
    "view": "view",
    "paper": "paper",
    "allocate": "allocate",
    "optimize": "optimize",
    "sensitivity": "sensitivity",
    "task": "task",
    "robots": "robots",
    "iso9283": "iso9283",
}


#: Phrase of a library message (the Python API's parameters) -> what the command line
#: calls it. A phrase is replaced where it starts a word; the first phrase listed wins
#: where two start at the same place (the longer ones come first).
LIBRARY_TO_CLI: tuple[tuple[str, str], ...] = (
    ("force=True", "--force"),
    ("yes=True", "--yes"),
    ("allow_outside_limits=True", "--allow-outside-limits"),
    ("pass on_unreachable='skip'", "pass --skip-unreachable"),
    ("quick=True", "--quick"),
    ('out="', '--out "'),
    ("use another results store", "use another --out"),
    ("with n_samples=", "with --samples "),
    ("with samples=", "with --samples "),
    ("(samples=)", "(--samples)"),
    ("scheduler=/workers= and client=", "--scheduler/--workers"),
    ("give scheduler= or workers=", "give --scheduler or --workers"),
    ("scheduler=", "--scheduler "),
    ("memory_budget=", "--memory-budget "),
    (
        "raise the budget with PINCLEAR_MEMORY_BUDGET)",
        "raise the budget with PINCLEAR_MEMORY_BUDGET or --memory-budget)",
    ),
    ("q for closed chain", "--q for closed chain"),
    ("n=(kx, ky, 1)", "--n kx,ky,1"),
)
_LIBRARY_PHRASE = re.compile("|".join(rf"(?<![\w.=-]){re.escape(lib)}" for lib, _ in LIBRARY_TO_CLI))
_CLI_PHRASE = dict(LIBRARY_TO_CLI)


def cli_message(exc: BaseException | str) -> str:
    """The message of ``exc`` with its library phrases in the command line's terms
    (:data:`LIBRARY_TO_CLI`)."""
    return _LIBRARY_PHRASE.sub(lambda m: _CLI_PHRASE[m.group(0)], str(exc))


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The argument parser with every available subcommand, or only with ``only`` (the
    command about to run: only its module is imported)."""
    from .._version import __version__
    from .common import OneLineParser
    from .helptext import ParagraphFormatter, finish_subparser

    parser = OneLineParser(
        prog="pinclear",
        description="Kinematic reliability of manipulators with joint clearances (Pinocchio).",
        epilog="example:\n"
        "  pinclear robots                               # the robot names\n"
        "  pinclear pf paper_3r --q 0.3,-1.0,-1.2        # p_f at one pose\n"
        "  pinclear COMMAND --help                       # each command's options and examples",
        formatter_class=ParagraphFormatter,
    )
    parser.add_argument("--version", action="version", version=f"pinclear {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name, module in SUBCOMMANDS.items():
        if only is not None and name != only:
            continue
        try:
            mod = importlib.import_module(f"{__name__}.{module}")
        except ModuleNotFoundError as exc:
            if exc.name and exc.name.startswith("pinclear"):
                continue  # subcommand not part of this build
            raise
        mod.add_parser(sub)
        if name in sub.choices:
            finish_subparser(name, sub.choices[name])
    return parser


def console() -> int:
    """The ``pinclear`` command (and ``python -m pinclear``): :func:`main` on ``sys.argv``.

    The process ends right after, so the interpreter's final collection of cyclic
    garbage (a full pass over every object numpy, Pinocchio and the command made: 10-15 ms
    here) has nothing left to free that matters; ``gc.freeze`` moves the objects out of
    its reach. Outputs are closed by the commands themselves, ``atexit`` handlers still
    run, and module teardown still frees every object outside a cycle.
    """
    import gc

    status = main()
    gc.freeze()
    return status


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit status (0 ok, 1 failure found by a check, 2 error)."""
    from .._budget import use_budget
    from .common import attach_negative_values

    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(_command_of(argv))
    try:
        args = parser.parse_args(attach_negative_values(parser, argv))
    except SystemExit as exc:  # --help, --version, or a one-line usage error (exit 2)
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    try:
        with use_budget(getattr(args, "memory_budget", None)):
            return int(args.run(args) or 0)
    except PinclearError as exc:
        print(f"pinclear {args.command}: error: {cli_message(exc)}", file=sys.stderr)
        return 2
    except UnicodeDecodeError as exc:  # a binary file where text was expected
        print(
            f"pinclear {args.command}: error: an input file is not UTF-8 text ({exc.reason} at "
            f"byte {exc.start})",
            file=sys.stderr,
        )
        return 2
    except BrokenPipeError:  # output piped into e.g. `head`
        sys.stderr.close()
        return 0
    except OSError as exc:  # unreadable input, unwritable output
        where = f' "{exc.filename}"' if exc.filename else ""
        print(f"pinclear {args.command}: error: cannot use{where}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except MemoryError:
        print(
            f"pinclear {args.command}: error: out of memory; use a smaller request or lower "
            "PINCLEAR_MEMORY_BUDGET / --memory-budget so it is refused before it starts",
            file=sys.stderr,
        )
        return 2
    except KeyboardInterrupt:
        _ignore_further_interrupts()  # a second Ctrl-C must not kill the exit half-way
        print(f"pinclear {args.command}: interrupted", file=sys.stderr)
        return 130


def _command_of(argv: Sequence[str]) -> str | None:
    """The subcommand ``argv`` starts with, or None (``--help``, ``--version``, a typo:
    then every subcommand is loaded, for the full listing)."""
    return argv[0] if argv and argv[0] in SUBCOMMANDS else None


def _ignore_further_interrupts() -> None:
    """Ignore SIGINT from here on (main thread only; elsewhere nothing to do)."""
    import signal

    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:
        pass
