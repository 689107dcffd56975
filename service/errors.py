"""User-facing errors: one line on stderr, never a traceback.

`UserError` (exit 2) is a mistake in an argument or an input file; `ServiceConfigError` (exit 78,
EX_CONFIG from sysexits.h) is a service configuration the service cannot start with, so
a supervisor (systemd) can tell a broken configuration from a crash; `UnavailableError`
(exit 75, EX_TEMPFAIL) is a condition of the moment, a port in use or no router, which a
supervisor should retry.
"""

from __future__ import annotations

EX_USAGE_ERROR = 2
EX_TEMPFAIL = 75
EX_CONFIG = 78


class UserError(Exception):
    """A mistake in the user's input (argument, file, configuration); the message says which."""


class ServiceConfigError(UserError):
    """The service's configuration (or a file it names) is unusable; exit status 78."""


class UnavailableError(Exception):
    """Something the command needs is not available now (the message names it); exit 75."""


MAX_MESSAGE_CHARS = 400


def one_line(exc: BaseException) -> str:
    """An error's message as one line of a readable length (a hostile file's value quoted
    in it can be megabytes)."""
    text = " ".join(str(exc).split())
    if len(text) > MAX_MESSAGE_CHARS:
        text = f"{text[:MAX_MESSAGE_CHARS]}... ({len(text):,} characters in all)"
    return text
