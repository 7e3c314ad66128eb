"""The one base class of the errors a user can cause (bad input, a bad file, a bad request).

The command line reports a :class:`UserError` in one line and exits with status 2; any
other exception is a bug and shows its traceback.  Every subclass is also a
:class:`ValueError`, so ``except ValueError`` keeps working for callers of the library.
"""

from __future__ import annotations

__all__ = ["UserError"]


class UserError(ValueError):
    """Something the user asked for or gave cannot be done; the message says what and where."""
