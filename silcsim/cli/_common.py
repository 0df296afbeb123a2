"""What the commands share: the --threads option, a results folder named
by its folder or by the campaign file, quantities whose unit must be given."""
from __future__ import annotations

import re
from pathlib import Path

import click

from ..errors import SilcsimError

THREADS_HELP = "threads per run (0: automatic: all cores for one run, cores / jobs in a pool)"

_BARE_NUMBER = re.compile(r"^\s*[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?\s*$")


def threads_option(**kw):
    return click.option("--threads", type=click.IntRange(min=0), default=None,
                        help=THREADS_HELP, **kw)


def results_folder(arg: str, command: str) -> Path:
    """A results folder given as itself or as the campaign file that names it; a missing
    folder is an input error that names the folder and how to fill it."""
    p = Path(arg)
    if p.is_file():
        from ..campaign import load_campaign

        out = Path(load_campaign(p).output)
        if not out.exists():
            raise SilcsimError(f"{command}: {out} (the output of {arg}) does not exist yet; "
                               f"run `silcsim run {arg}` first")
        return out
    if not p.exists():
        raise SilcsimError(f"results folder not found: {arg} (give a campaign's results "
                           f"folder, or its campaign file)")
    return p


def quantity_with_unit(text: str, kind: str, flag: str, example: str) -> float:
    """A quantity where a bare number would be ambiguous (MPa or GPa?): the unit is
    required."""
    from ..config import parse_quantity

    if _BARE_NUMBER.match(str(text)):
        raise SilcsimError(f"{flag} {text}: give the unit, e.g. {example}")
    return parse_quantity(text, kind, flag)
