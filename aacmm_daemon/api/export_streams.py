"""Whole-session exports as streamed responses, whatever the file format.

The points are read a page at a time, each page its own short read of the store, so a large
export never holds the store's thread (and the captures queued behind it); the renderer runs
in a worker thread, and its output goes out in chunks as it is produced. A format is a
`Renderer`: it takes the points as an iterator and returns the file as text or bytes, or, to
keep memory bounded whatever the session's size, as an iterable of chunks.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence

from fastapi.responses import StreamingResponse

from aacmm_daemon.services import NotFoundError
from aacmm_daemon.store import Store, StoredPoint

PAGE_POINTS = 2000
CHUNK_BYTES = 64 * 1024

Renderer = Callable[[Iterator[StoredPoint]], str | bytes | Iterable[str | bytes]]
Transform = Callable[[Sequence[StoredPoint]], Sequence[StoredPoint]]


def session_points(
    store: Store, session_id: int, transform: Transform | None = None
) -> Iterator[StoredPoint]:
    """Every point of the session in capture order, `transform`ed a page at a time. Raises
    NotFoundError at once (before anything is streamed) if there is no such session."""
    first = store.points(session_id, 0, PAGE_POINTS)
    if first is None:
        raise NotFoundError(f"session {session_id} does not exist")
    return _pages(store, session_id, first, transform)


def _pages(
    store: Store,
    session_id: int,
    page: list[StoredPoint] | None,
    transform: Transform | None,
) -> Iterator[StoredPoint]:
    while page:
        yield from transform(page) if transform is not None else page
        if len(page) < PAGE_POINTS:
            return
        page = store.points(session_id, page[-1].id, PAGE_POINTS)


def _chunks(produced: str | bytes | Iterable[str | bytes]) -> Iterator[bytes]:
    parts = [produced] if isinstance(produced, str | bytes) else produced
    for part in parts:
        data = part.encode() if isinstance(part, str) else part
        for start in range(0, len(data), CHUNK_BYTES):
            yield data[start : start + CHUNK_BYTES]


def export_response(
    render: Renderer, points: Iterator[StoredPoint], media_type: str, filename: str
) -> StreamingResponse:
    """`render(points)` streamed (Starlette iterates a plain iterator in its thread pool)."""

    def body() -> Iterator[bytes]:
        yield from _chunks(render(points))

    return StreamingResponse(
        body(),
        media_type=media_type,
        headers={"Content-Disposition": f'inline; filename="{filename}"'},
    )
