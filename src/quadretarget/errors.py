"""The project's one exception type for bad input; the CLI prints it as one line."""


class QuadretargetError(Exception):
    """Bad input or an impossible request: the message is shown to the user as is."""
