"""User-facing errors: the CLI prints them as one line and exits with code 2."""


class UserError(Exception):
    """Bad input (file, name, value). The message says what, where, and what was expected."""
