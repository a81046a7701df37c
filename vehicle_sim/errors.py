"""The simulator's one user error: a configuration a user can get wrong (one line, exit 2)."""


class UsageError(Exception):
    """A configuration a user can get wrong (one line, exit code 2)."""
