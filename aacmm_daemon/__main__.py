"""Allow ``python -m aacmm_daemon``."""

from aacmm_daemon.cli import main

# Guarded: a child started with "spawn" (the emulated arm of ``serve --emulator``) imports the
# parent's main module again, and must not run the command line a second time.
if __name__ == "__main__":
    raise SystemExit(main())
