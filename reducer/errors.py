"""Exceptions of the suite. Every message names the field or place, the value and what is allowed."""

import signal


class ThreeRingError(Exception):
    """Base of all errors the suite raises on purpose."""


class DesignError(ThreeRingError, ValueError):
    """A design or case file, or a value in it, is invalid."""


class GeometryError(ThreeRingError, ValueError):
    """A gear pair cannot be built or meshed (pointed teeth, interference, no contact)."""


class SolverError(ThreeRingError, RuntimeError):
    """A run diverged or cannot be carried out; the message says when and where."""


class OutputError(ThreeRingError, OSError):
    """An output path cannot or may not be written (a foreign file, a file where a folder is needed, a lock)."""


class CorruptFileError(ThreeRingError, ValueError):
    """A file the suite wrote earlier (cache, calibration, record) is truncated, edited or not what it claims."""


class Interrupted(KeyboardInterrupt):
    """The command was stopped by a signal (SIGINT from Ctrl-C, SIGTERM); ``signum`` is its number (the exit
    status is 128 + it). A KeyboardInterrupt, so that no ``except Exception`` (ours or a library's) swallows it.
    Raised by the command line's handler (cli.main) and by a study's (studies.distributed.interruptible)."""

    def __init__(self, signum: int) -> None:
        self.signum = int(signum)
        super().__init__(signal.Signals(self.signum).name)

    @property
    def exit_code(self) -> int:
        return 128 + self.signum
