"""Typed store errors, so callers (the HTTP layer above all) can map them without parsing text."""

from __future__ import annotations


class StoreError(Exception):
    """Base of every error the store raises; sqlite3 errors never escape raw."""


class StoreClosedError(StoreError):
    """The store was closed (or its owner thread stopped) before the request could run."""


class InvalidRecordError(StoreError, ValueError):
    """The caller's data has the wrong shape or type; nothing was written."""


class MissingRecordError(StoreError):
    """A write refers to a row that does not exist (a session, parameter set, ...)."""


class ConflictError(StoreError):
    """The write is well formed but contradicts what is stored (a closed session, a duplicate)."""


class StoreFullError(StoreError):
    """The disk (or the database's size limit) is full; nothing of the request was saved."""
