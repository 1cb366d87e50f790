"""The console's files, read once from the package and served under a content-hashed path.

The page (`/`) is small and always revalidated; the scripts, styles and icon live under
`/console/<digest>/...`, where the digest covers every file, so they can be cached for good:
a daemon with other files has another digest, and the page names the new one.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from importlib import resources

CONTENT_TYPES = {
    ".html": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".svg": "image/svg+xml",
}
PAGE = "index.html"
DIGEST_MARK = "{{assets}}"
"""Replaced in the page by the assets' base path, e.g. `console/3f2a9c1d0b4e`."""

CONTENT_SECURITY_POLICY = (
    "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self'; "
    "connect-src 'self'; object-src 'none'; base-uri 'none'; form-action 'self'; "
    "frame-ancestors 'none'"
)
SECURITY_HEADERS = {
    "Content-Security-Policy": CONTENT_SECURITY_POLICY,
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
    "X-Frame-Options": "DENY",
    "Cross-Origin-Opener-Policy": "same-origin",
}
PAGE_CACHE = "no-cache"
ASSET_CACHE = "public, max-age=31536000, immutable"


@dataclass(frozen=True)
class Asset:
    body: bytes
    content_type: str
    etag: str
    cache_control: str

    def headers(self) -> dict[str, str]:
        return {
            **SECURITY_HEADERS,
            "Content-Type": self.content_type,
            "ETag": self.etag,
            "Cache-Control": self.cache_control,
        }


def _etag(body: bytes) -> str:
    return '"' + hashlib.sha256(body).hexdigest()[:20] + '"'


class ConsoleAssets:
    """Every console file in memory; `page` is `/`, `asset(path)` one file under the digest."""

    def __init__(self, package: str = "aacmm_daemon.console") -> None:
        root = resources.files(package).joinpath("static")
        files: dict[str, bytes] = {}
        pending = [(root, "")]
        while pending:
            folder, prefix = pending.pop()
            for entry in folder.iterdir():
                name = f"{prefix}{entry.name}"
                if entry.is_dir():
                    pending.append((entry, f"{name}/"))
                elif any(name.endswith(ext) for ext in CONTENT_TYPES):
                    files[name] = entry.read_bytes()
        if PAGE not in files:
            raise FileNotFoundError(f"the console has no {PAGE} in {root}")
        digest = hashlib.sha256()
        for name in sorted(files):
            digest.update(name.encode() + b"\0" + files[name] + b"\0")
        self.digest = digest.hexdigest()[:12]
        self.base = f"console/{self.digest}"
        page = files.pop(PAGE).replace(DIGEST_MARK.encode(), self.base.encode())
        self.page = Asset(page, CONTENT_TYPES[".html"], _etag(page), PAGE_CACHE)
        self._assets = {
            name: Asset(body, _content_type(name), _etag(body), ASSET_CACHE)
            for name, body in files.items()
        }

    def asset(self, digest: str, path: str) -> Asset | None:
        """The file at `path` if `digest` is this build's; None otherwise (a 404)."""
        if digest != self.digest:
            return None
        return self._assets.get(path)

    def names(self) -> list[str]:
        return sorted(self._assets)


def _content_type(name: str) -> str:
    return CONTENT_TYPES["." + name.rpartition(".")[2]]
