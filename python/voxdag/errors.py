"""Errors raised by voxdag: one class per library error code, all subclasses of Error.

Every library failure raises an Error subclass carrying

- ``code``: the stable numeric code (include/voxdag/error.hpp), e.g. 2 for truncated;
- ``code_name``: its short name, e.g. ``"truncated"``;
- ``message``: one line saying what is wrong;
- ``file``: the file concerned, or None;
- ``offset``: the byte offset in that file, or None.

``str(error)`` is the library's one-line form "FILE: at byte OFFSET: MESSAGE [code]".
Wrong argument types raise TypeError; a failure raised by a progress callback propagates as is,
and Ctrl-C raises KeyboardInterrupt.
"""

from __future__ import annotations

from typing import Optional


class Error(Exception):
    """A voxdag library error: code, code_name, message, file and offset (see the module doc)."""

    code: int = -1
    code_name: str = ""

    def __init__(self, message: str, file: Optional[str] = None, offset: Optional[int] = None,
                 text: Optional[str] = None) -> None:
        super().__init__(text if text is not None else message)
        self.message = message
        self.file = file
        self.offset = offset


class IoError(Error):
    """The operating system refused: open, read, write or rename failed (code 1)."""
    code, code_name = 1, "io"


class TruncatedError(Error):
    """The file ends before a declared structure does (code 2)."""
    code, code_name = 2, "truncated"


class BadMagicError(Error):
    """Not a file of the expected kind (code 3)."""
    code, code_name = 3, "bad-magic"


class UnsupportedError(Error):
    """A valid file using a feature or version voxdag does not read (code 4)."""
    code, code_name = 4, "unsupported"


class CorruptError(Error):
    """A field is out of range or inconsistent with another (code 5)."""
    code, code_name = 5, "corrupt"


class ChecksumError(Error):
    """A section checksum does not match (code 6)."""
    code, code_name = 6, "checksum"


class TooLargeError(Error):
    """A declared size exceeds what the file or a limit allows (code 7)."""
    code, code_name = 7, "too-large"


class InvalidArgumentError(Error, ValueError):
    """A setting or argument is out of range (code 8); also a ValueError."""
    code, code_name = 8, "invalid-argument"


class EmptyError(Error):
    """The input holds nothing to build from (code 9)."""
    code, code_name = 9, "empty"


class InterruptedError(Error):  # noqa: A001 - voxdag.InterruptedError, not the builtin
    """A progress callback returned False and the call stopped (code 10)."""
    code, code_name = 10, "interrupted"


_BY_CODE = {cls.code: cls for cls in (IoError, TruncatedError, BadMagicError, UnsupportedError,
                                      CorruptError, ChecksumError, TooLargeError,
                                      InvalidArgumentError, EmptyError, InterruptedError)}


def _make(code: int, code_name: str, message: str, file: Optional[str], offset: Optional[int],
          text: str) -> Error:
    """The exception for a library error (called by the extension)."""
    cls = _BY_CODE.get(code)
    if cls is None:  # a code newer than this file: still an Error with its number
        cls = type(f"Error{code}", (Error,), {"code": code, "code_name": code_name})
    return cls(message, file, offset, text)
