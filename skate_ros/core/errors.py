"""Errors raised by the core layer. Each message says where and what."""
from __future__ import annotations


class SkateError(Exception):
    """Base class of every error skate_ros raises on purpose."""


class ParameterError(SkateError, ValueError):
    """A parameter is missing, unknown, of the wrong type or outside its physical range."""


class DataError(SkateError, ValueError):
    """Input data cannot be used as given (wrong shape, units, too few valid samples...)."""


class FormatError(SkateError):
    """A file is malformed, truncated or not of the expected kind."""


class ProtocolError(SkateError):
    """A network packet is malformed. Carries the byte offset and the field being read."""

    def __init__(self, message: str, *, offset: int | None = None, field: str | None = None):
        where = []
        if field is not None:
            where.append(f'field {field!r}')
        if offset is not None:
            where.append(f'offset {offset}')
        super().__init__(f"{message} ({', '.join(where)})" if where else message)
        self.offset = offset
        self.field = field
