"""Pages of every list: `limit` items with an id (or name) after the `after` cursor, and the
`next` page's path in the response while there are more.

A list is never read whole: one unbounded read would hold the store's thread (and with it
every capture) for as long as it takes to load, and the whole answer in memory at once.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Annotated, TypeVar

from fastapi import Depends, Path, Query, Request

T = TypeVar("T")

DEFAULT_LIMIT = 100
MAX_LIMIT = 1000
DEFAULT_POINT_LIMIT = 1000
MAX_POINT_LIMIT = 10000
MAX_ID = (1 << 63) - 1
"""SQLite's largest integer: ids (and cursors) are at most this."""

PathId = Annotated[int, Path(ge=1, le=MAX_ID, description="a positive integer id")]
"""Every id in a path: what the store can hold, so a larger one is a 422, not a 404."""

AFTER_DESCRIPTION = "cursor: only items with an id greater than this (the last id of a page)"


@dataclass(frozen=True)
class Page:
    """Which slice of a list a request asked for."""

    limit: int
    after: int | str = 0

    @property
    def fetch(self) -> int:
        """One row more than the page, to know whether another page follows."""
        return self.limit + 1

    def cut(
        self, request: Request, rows: Sequence[T], cursor: Callable[[T], int | str]
    ) -> tuple[list[T], str | None]:
        """The page's rows (of `fetch` read) and the next page's path, or None at the end."""
        if len(rows) <= self.limit:
            return list(rows), None
        kept = list(rows[: self.limit])
        url = request.url.include_query_params(after=cursor(kept[-1]), limit=self.limit)
        return kept, f"{url.path}?{url.query}"


def _page(
    limit: Annotated[
        int, Query(ge=1, le=MAX_LIMIT, description=f"items per page (at most {MAX_LIMIT})")
    ] = DEFAULT_LIMIT,
    after: Annotated[int, Query(ge=0, le=MAX_ID, description=AFTER_DESCRIPTION)] = 0,
) -> Page:
    return Page(limit, after)


def _point_page(
    limit: Annotated[
        int,
        Query(ge=1, le=MAX_POINT_LIMIT, description=f"points per page (at most {MAX_POINT_LIMIT})"),
    ] = DEFAULT_POINT_LIMIT,
    after: Annotated[int, Query(ge=0, le=MAX_ID, description=AFTER_DESCRIPTION)] = 0,
) -> Page:
    return Page(limit, after)


def _name_page(
    limit: Annotated[
        int, Query(ge=1, le=MAX_LIMIT, description=f"items per page (at most {MAX_LIMIT})")
    ] = DEFAULT_LIMIT,
    after: Annotated[
        str, Query(max_length=200, description="cursor: only probes named after this one")
    ] = "",
) -> Page:
    return Page(limit, after)


PageQuery = Annotated[Page, Depends(_page)]
PointPageQuery = Annotated[Page, Depends(_point_page)]
NamePageQuery = Annotated[Page, Depends(_name_page)]
