"""`GET /`: the technician's console, and its scripts and styles (see `aacmm_daemon.console`).

Left out of the OpenAPI schema: these are a page for people, not API operations.
"""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import Response

from aacmm_daemon.console import ConsoleAssets
from aacmm_daemon.console.assets import Asset
from aacmm_daemon.services import NotFoundError


def _respond(asset: Asset, request: Request) -> Response:
    """The file, or 304 when the browser already holds this version."""
    tags = request.headers.get("if-none-match", "")
    if asset.etag in {tag.strip().removeprefix("W/") for tag in tags.split(",")}:
        headers = asset.headers()
        del headers["Content-Type"]
        return Response(status_code=304, headers=headers)
    return Response(asset.body, headers=asset.headers())


def build_router(assets: ConsoleAssets) -> APIRouter:
    router = APIRouter(include_in_schema=False)

    @router.get("/")
    async def page(request: Request) -> Response:
        return _respond(assets.page, request)

    @router.get("/console/{digest}/{path:path}")
    async def asset(digest: str, path: str, request: Request) -> Response:
        found = assets.asset(digest, path)
        if found is None:
            raise NotFoundError(f"the console has no file {path!r} in build {digest!r}")
        return _respond(found, request)

    return router
