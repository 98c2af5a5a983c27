"""The one exception type for user errors (bad configs, missing files, bad overrides).

The CLI prints its one-line message and exits with status 2, without a traceback.
"""


class UserError(Exception):
    """A mistake in what the user asked for; the message says what and where, in one line."""
