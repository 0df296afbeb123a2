"""User-facing errors: one line, naming the field and the fix."""


class SilcsimError(Exception):
    """An error caused by the user's input or run conditions, shown as one line."""


class ConfigError(SilcsimError):
    """Bad configuration: unknown key, wrong unit, impossible value."""


class SimulationError(SilcsimError):
    """A run that cannot continue (blow-up, dt too large)."""


class RunInterrupted(SilcsimError):
    """Stopped by SIGTERM/SIGUSR1 after writing a checkpoint: run it again to resume."""


#: exit codes of the `silcsim` command (docs/exit-codes in README)
EXIT_OK = 0
EXIT_FAILED_JOBS = 1       # a campaign (or run-job) finished, with failed jobs
EXIT_USAGE = 2             # the command line itself is wrong (click)
EXIT_INPUT = 3             # bad configuration, input file or output location
EXIT_SIMULATION = 4        # a run could not continue (blow-up, dt too large)
EXIT_INTERNAL = 5          # a bug in silcsim (an unexpected exception), one line too
EXIT_RESUMABLE = 75        # stopped by SIGTERM/SIGUSR1 after a checkpoint: run it again
EXIT_INTERRUPTED = 130     # Ctrl-C


def exit_code(err: BaseException) -> int:
    if isinstance(err, RunInterrupted):
        return EXIT_RESUMABLE
    return EXIT_SIMULATION if isinstance(err, SimulationError) else EXIT_INPUT
