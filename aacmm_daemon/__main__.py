"""Allow ``python -m aacmm_daemon``."""

from aacmm_daemon.cli import main

raise SystemExit(main())
