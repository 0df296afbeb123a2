"""The `silcsim` command: a thin click layer that parses and calls the packages."""
from __future__ import annotations

import importlib
import os
import sys

import click

from .. import __version__
from ..errors import EXIT_INPUT, EXIT_INTERNAL, SilcsimError, exit_code

# (module under silcsim.cli, click command attribute); each module only parses and calls
_COMMANDS = [
    ("specimen_cmd", "specimen"),
    ("simulate_cmd", "simulate"),
    ("campaign_cmd", "expand"),
    ("campaign_cmd", "run"),
    ("campaign_cmd", "submit"),
    ("campaign_cmd", "run_job"),
    ("campaign_cmd", "status"),
    ("report_cmd", "aggregate"),
    ("report_cmd", "report"),
    ("calibrate_cmd", "calibrate"),
    ("compile_cmd", "compile_cmd"),
]


class _Group(click.Group):
    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except SilcsimError as e:
            click.echo(f"error: {e}", err=True)
            sys.exit(exit_code(e))
        except OSError as e:       # an unwritable output folder, a full disk, ...
            where = f" {e.filename}" if getattr(e, "filename", None) else ""
            click.echo(f"error: cannot use{where}: {e.strerror or e} (check the path and "
                       f"its permissions)", err=True)
            sys.exit(EXIT_INPUT)
        except (click.ClickException, click.exceptions.Exit, click.exceptions.Abort,
                KeyboardInterrupt, SystemExit):
            raise
        except MemoryError:
            click.echo("error: out of memory (is the specimen or the campaign far larger "
                       "than meant? check specimen.resolution and the sweep)", err=True)
            sys.exit(EXIT_INPUT)
        except Exception as e:  # noqa: BLE001 - never a traceback on the terminal
            if os.environ.get("SILCSIM_DEBUG"):
                raise
            first = (str(e).splitlines() or [""])[0][:300]
            click.echo(f"error: internal error {type(e).__name__}: {first} (a bug in "
                       f"silcsim: please report it with the command; SILCSIM_DEBUG=1 shows "
                       f"the traceback)", err=True)
            sys.exit(EXIT_INTERNAL)


@click.group(cls=_Group)
@click.version_option(__version__, prog_name="silcsim")
def main():
    """Virtual Short Impact Load Cell tests (bonded-particle DEM)."""


for _mod, _attr in _COMMANDS:
    try:
        _m = importlib.import_module(f"{__name__}.{_mod}")
    except ModuleNotFoundError as _e:  # a command module not written yet
        if _e.name != f"{__name__}.{_mod}":
            raise
        continue
    main.add_command(getattr(_m, _attr))
