"""User-facing errors: the CLI prints the message on one line and exits with code 2."""


class UserError(Exception):
    """A mistake in the user's input (bad flag, missing file, ...); the message names the problem and the fix."""
