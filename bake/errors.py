"""Errors the user can act on: one line of what is wrong and what to do."""


class WoodbakeError(Exception):
    """A failure caused by the input or the options, reported as one line (exit 1)."""

    exit_code = 1


class UsageError(WoodbakeError):
    """A bad option value or combination (exit 2, like click's own usage errors)."""

    exit_code = 2
