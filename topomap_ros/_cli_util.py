"""Shared by the command-line tools: usage errors as one line and exit code 2."""

from __future__ import annotations

import argparse
from typing import NoReturn

__all__ = ['EXIT_INPUT', 'one_line_parser']

EXIT_INPUT = 2


def one_line_parser(tool: str) -> type[argparse.ArgumentParser]:
    """An ArgumentParser class whose usage errors are ``<tool>: error: ...`` on one line.

    Subcommand parsers made by ``add_subparsers`` inherit the class, so their errors
    are one line too.
    """

    class OneLineParser(argparse.ArgumentParser):
        def error(self, message: str) -> NoReturn:
            self.exit(EXIT_INPUT, f'{tool}: error: {message} (see: {self.prog} --help)\n')

    return OneLineParser
