"""The technician's console: a single page of hand-written HTML, ES modules and CSS.

The files ship inside the package (`static/`) and use nothing but the daemon's public API, so
the console works on an offline shop-floor PC and anything it does a script can do too.
"""

from aacmm_daemon.console.assets import ConsoleAssets

__all__ = ["ConsoleAssets"]
