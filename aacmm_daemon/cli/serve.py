"""Run the daemon: the HTTP API over a real arm (--serial DEVICE) or the emulated one (--emulator).

Settings come from the TOML file (--config, default /etc/aacmm-daemon/config.toml when it
exists), then AACMM_* environment variables, then these flags. The API token is read from
AACMM_API_TOKEN only (a token on the command line would show in `ps`).

With --emulator the daemon serves the built-in emulated arm on a pty, through the same driver
as real hardware, takes the emulator options of `aacmm-daemon emulate`, and adds the
/v1/emulator routes (pose, trigger, truth).
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path
from typing import Any

HELP = "run the daemon and its HTTP API (--serial DEVICE or --emulator)"

log = logging.getLogger("aacmm_daemon.serve")

EMULATOR_SETTINGS = {
    "rate": "rate_hz",
    "seed": "seed",
    "pose": "pose_deg",
    "trigger_every": "trigger_every_s",
    "corrupt_rate": "corrupt_rate",
    "drop_rate": "drop_rate",
    "disconnect_every": "disconnect_every_s",
    "truth": "truth_parameters",
    "temperature": "temperature",
}
"""Emulator flags that are also settings ([emulator] table, AACMM_EMULATOR__*)."""


def _emulator_defaults() -> dict[str, Any]:
    """The emulate command's own defaults for every emulator option."""
    from aacmm_daemon.emulator.options import add_emulator_arguments

    probe = argparse.ArgumentParser(add_help=False)
    add_emulator_arguments(probe)
    return vars(probe.parse_args([]))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from aacmm_daemon.emulator.options import add_emulator_arguments

    arm = parser.add_mutually_exclusive_group()
    arm.add_argument(
        "--emulator", action="store_true", default=None, help="serve the built-in emulated arm"
    )
    arm.add_argument(
        "--serial", metavar="DEVICE", help="the arm's serial device or pyserial URL (/dev/aacmm)"
    )
    parser.add_argument("--host", help="address to listen on (default 127.0.0.1)")
    parser.add_argument("--http-port", type=int, metavar="PORT", help="HTTP port (default 8780)")
    parser.add_argument("--data-dir", metavar="DIR", help="directory of the SQLite store")
    parser.add_argument("--config", metavar="FILE", help="TOML config file")
    parser.add_argument("--baudrate", type=int, metavar="BPS", help="serial speed (921600)")
    parser.add_argument("--log-level", metavar="LEVEL", help="DEBUG, INFO, WARNING or ERROR")
    inspection = parser.add_argument_group("inspection software (I++ DME, generic point output)")
    inspection.add_argument(
        "--ippdme-port", type=int, metavar="PORT", help="serve I++ DME on PORT (standard: 1294)"
    )
    inspection.add_argument(
        "--ippdme-host", metavar="ADDRESS", help="address of the I++ server (default 127.0.0.1)"
    )
    inspection.add_argument(
        "--ippdme-allow",
        action="append",
        metavar="ADDRESS",
        help="an I++ client allowed besides loopback (address or network; repeatable)",
    )
    inspection.add_argument(
        "--point-output",
        action="append",
        metavar="TARGET",
        help="send X,Y,Z per probe trigger to tcp://HOST:PORT (connect), "
        "tcp-listen://HOST:PORT or a serial device; ?ijk=1 adds I,J,K (repeatable)",
    )
    group = parser.add_argument_group("emulator options (with --emulator, as for `emulate`)")
    add_emulator_arguments(group)
    # None marks "not given", so the config file and environment are not overridden.
    parser.set_defaults(**dict.fromkeys(_emulator_defaults(), None))


def _overrides(args: argparse.Namespace) -> dict[str, Any]:
    emulator: dict[str, Any] = {
        setting: getattr(args, flag) for flag, setting in EMULATOR_SETTINGS.items()
    }
    if args.emulator:
        emulator["enabled"] = True
    elif args.serial is not None:
        emulator["enabled"] = False
    return {
        "serial_device": args.serial,
        "host": args.host,
        "http_port": args.http_port,
        "data_dir": args.data_dir,
        "baudrate": args.baudrate,
        "log_level": args.log_level,
        "ippdme_port": args.ippdme_port,
        "ippdme_host": args.ippdme_host,
        "ippdme_allow": args.ippdme_allow,
        "point_outputs": args.point_output,
        "emulator": emulator,
    }


def _emulator_arguments(args: argparse.Namespace, settings: Any) -> argparse.Namespace:
    """The emulate-style namespace: flags, then settings for the options that are settings."""
    values = _emulator_defaults()
    values.update({k: v for k, v in vars(args).items() if k in values and v is not None})
    emulator = settings.emulator
    pose = emulator.pose_deg
    values.update(
        rate=str(emulator.rate_hz),
        seed=str(emulator.seed),
        pose=None if pose is None else ",".join(repr(float(q)) for q in pose),
        trigger_every=None if emulator.trigger_every_s is None else str(emulator.trigger_every_s),
        corrupt_rate=str(emulator.corrupt_rate),
        drop_rate=str(emulator.drop_rate),
        disconnect_every=(
            None if emulator.disconnect_every_s is None else str(emulator.disconnect_every_s)
        ),
        truth=None if emulator.truth_parameters is None else str(emulator.truth_parameters),
        temperature=emulator.temperature,
    )
    return argparse.Namespace(**values)


def build_daemon(args: argparse.Namespace) -> Any:
    """Settings from every source, the emulator when asked for, and the Daemon (not started)."""
    from aacmm_daemon.config import load_settings
    from aacmm_daemon.daemon import Daemon
    from aacmm_daemon.emulator.options import emulator_from_args
    from aacmm_daemon.logs import configure_logging

    settings = load_settings(None if args.config is None else Path(args.config), _overrides(args))
    configure_logging(settings.log_level)
    setup = None
    if settings.emulator.enabled:
        setup = emulator_from_args(_emulator_arguments(args, settings))
    return Daemon(settings, setup)


def run(args: argparse.Namespace) -> int:
    from aacmm_daemon.config import ConfigError
    from aacmm_daemon.daemon import DaemonError
    from aacmm_daemon.emulator.options import EmulatorOptionError
    from aacmm_daemon.logs import configure_logging
    from aacmm_daemon.store import StoreError

    try:
        configure_logging()
    except ValueError as exc:
        sys.stderr.write(f"aacmm-daemon serve: {exc}\n")
        return 2
    try:
        return build_daemon(args).run()
    except (ConfigError, DaemonError, EmulatorOptionError, StoreError) as exc:
        for line in str(exc).splitlines():
            sys.stderr.write(f"aacmm-daemon serve: {line}\n")
        return 2 if isinstance(exc, ConfigError | EmulatorOptionError) else 1
