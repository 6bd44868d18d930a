"""The one error type that reaches the user.

Anything the user can fix (a bad file, a wrong field, a missing device) is a
:class:`UserError`: the CLI prints its message as one line and exits with
code 2, without a traceback (a :class:`NoValidSuggestion` with code 3: the input
was read, but no pose near it is physically valid). Everything else is a bug and
keeps its traceback.
"""

EXIT_USAGE = 2
EXIT_NO_SUGGESTION = 3


class UserError(Exception):
    """A problem the user can fix; the message says where and what to do."""

    def __init__(self, message: str, *, where: str | None = None):
        self.where = where
        super().__init__(f"{where}: {message}" if where else message)


def cannot_read(e: OSError | UnicodeDecodeError) -> str:
    """Why a file could not be read, in words (not Python's repr of the exception)."""
    if isinstance(e, UnicodeDecodeError):
        return "cannot read: not a text file (UTF-8)"
    if isinstance(e, IsADirectoryError):
        return "cannot read: it is a folder; give a file"
    return f"cannot read: {e.strerror or e}"


class NoValidSuggestion(UserError):
    """The optimizer found no valid suggestion (docs/DESIGN.md, "Exit codes"): one line, exit 3."""

    exit_code = EXIT_NO_SUGGESTION

    def __init__(self, reason: str, *, where: str | None = None):
        super().__init__(f"no valid suggestion: {reason}", where=where)
