"""The project's exception types: bad input, and a run stopped by a signal."""


class QuadretargetError(Exception):
    """Bad input or an impossible request: the message is shown to the user as is."""


class Interrupted(KeyboardInterrupt):
    """The run was stopped by signal ``signum`` (SIGINT or SIGTERM): raised by the
    command line's signal handler, so SIGTERM unwinds like Ctrl-C (every ``finally``
    runs and removes the temporary outputs)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = int(signum)
