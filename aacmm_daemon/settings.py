"""The daemon's settings model: every setting, its default and its check, in one frozen object.

Validation lives on the model so that a `Settings` built directly (tests, the daemon's own
callers) is held to the same rules as one read by `aacmm_daemon.config.load_settings`, which
layers the file, the environment and the flags and names the source of each bad value.
"""

from __future__ import annotations

import ipaddress
import json
import logging
import os
import re
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, TypeVar

import platformdirs
from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    FilePath,
    NonNegativeInt,
    PositiveFloat,
    PositiveInt,
    SecretStr,
    ValidationInfo,
    field_validator,
)
from pydantic_settings import (
    BaseSettings,
    NoDecode,
    PydanticBaseSettingsSource,
    SettingsConfigDict,
)

from aacmm_daemon.logs import DEFAULT_LOG_LEVEL, parse_level

APP_NAME = "aacmm-daemon"
ENV_PREFIX = "AACMM_"
ENV_NESTED_DELIMITER = "__"
MIN_TOKEN_CHARS = 16

_ORIGIN = re.compile(r"\*|https?://[^/\s]+")
_HOST = re.compile(
    r"\*|([A-Za-z0-9_-]+\.)*[A-Za-z0-9_-]+\.?(:\d{1,5})?|\[[0-9A-Fa-f:.]+\](:\d{1,5})?"
)

T = TypeVar("T", int, float)


def systemd_directory(variable: str) -> Path | None:
    """systemd exports StateDirectory= and friends as colon-separated absolute paths."""
    first = os.environ.get(variable, "").split(":")[0]
    return Path(first) if first else None


def default_data_dir() -> Path:
    """systemd's StateDirectory when run as a service, the user's data directory otherwise."""
    return systemd_directory("STATE_DIRECTORY") or Path(platformdirs.user_data_dir(APP_NAME))


def _within(low: T, high: T) -> Callable[[T], T]:
    def check(value: T) -> T:
        if not low <= value <= high:
            raise ValueError(f"must be {low}..{high}")
        return value

    return check


def _list_from_text(value: object) -> object:
    """Environment variables and flags give lists as text: JSON or comma-separated."""
    if not isinstance(value, str):
        return value
    text = value.strip()
    if text.startswith("["):
        try:
            return json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(f"must be a JSON list or comma-separated values ({exc})") from None
    return [part.strip() for part in text.split(",") if part.strip()]


def _six_angles(value: object) -> object:
    value = _list_from_text(value)
    if isinstance(value, list | tuple) and len(value) != 6:
        raise ValueError(f"must be six joint angles q1..q6 in degrees, not {len(value)}")
    return value


Port = Annotated[int, AfterValidator(_within(0, 65535))]  # 0: any free port (tests)
RateHz = Annotated[int, AfterValidator(_within(1, 65535))]  # START_STREAM carries a u16
Probability = Annotated[float, AfterValidator(_within(0.0, 1.0))]
PoseDeg = Annotated[tuple[float, float, float, float, float, float], BeforeValidator(_six_angles)]


class EmulatorSettings(BaseModel):
    """The built-in emulated arm of `serve --emulator`; the options of `aacmm-daemon emulate`."""

    model_config = ConfigDict(extra="forbid", frozen=True, use_attribute_docstrings=True)

    enabled: bool = False
    """Serve the emulated arm instead of the serial device."""
    rate_hz: RateHz = 1000
    """Sample rate of the emulated arm, Hz."""
    seed: NonNegativeInt = 0
    """Seed of every random draw of the emulator (noise, faults)."""
    pose_deg: PoseDeg | None = None
    """Hold this pose, six joint angles in degrees; None: the emulator's own motion."""
    trigger_every_s: PositiveFloat | None = None
    """Fire the probe trigger periodically, seconds; None: only on request."""
    corrupt_rate: Probability = 0.0
    """Probability that a byte on the wire is flipped."""
    drop_rate: Probability = 0.0
    """Probability that a byte on the wire is lost."""
    disconnect_every_s: PositiveFloat | None = None
    """Simulate an unplug and replug periodically, seconds; None: never."""
    truth_parameters: FilePath | None = None
    """Parameter-set JSON of the arm's true geometry; None: nominal plus the paper's errors."""
    temperature: str | None = None
    """Temperature profile on the device clock (C, ramp:FROM:TO:S, warmup:FROM:TO:TAU_S),
    reported as TEMPERATURE (protocol 1.1); None: an arm without sensors."""

    @field_validator("temperature")
    @classmethod
    def _profile(cls, value: str | None) -> str | None:
        if value is not None:
            from aacmm_daemon.emulator.temperature import TemperatureProfile

            TemperatureProfile.parse(value)
        return value


class Settings(BaseSettings):
    """Everything `serve` needs. Build it with :func:`load_settings`, which reads the sources.

    It is a BaseSettings so the environment conventions (prefix, nested delimiter, list
    decoding) are declared here; constructing it directly validates exactly the given values.
    """

    model_config = SettingsConfigDict(
        env_prefix=ENV_PREFIX,
        env_nested_delimiter=ENV_NESTED_DELIMITER,
        env_ignore_empty=True,
        extra="forbid",
        frozen=True,
        use_attribute_docstrings=True,
    )

    serial_device: str | None = None
    """The arm's serial device (/dev/aacmm) or a pyserial URL (socket://host:port)."""
    baudrate: PositiveInt = 921600
    """Serial line speed, bit/s (ignored by USB CDC-ACM devices)."""
    emulator: EmulatorSettings = EmulatorSettings()
    """The emulated arm."""
    api_token: SecretStr | None = None
    """Bearer token required for writes; declared before host, whose check reads it."""
    host: str = "127.0.0.1"
    """Address the HTTP API listens on; anything but loopback requires api_token."""
    http_port: Port = 8780
    """TCP port of the HTTP API; 0 picks a free one (the daemon logs which)."""
    data_dir: Path = Field(default_factory=default_data_dir)
    """Directory of the SQLite store."""
    cors_origins: Annotated[list[str], NoDecode] = Field(default_factory=list)
    """Browser origins allowed to call the API (scheme://host[:port], or *)."""
    allowed_hosts: Annotated[list[str], NoDecode] = Field(default_factory=list)
    """Host names (name or name:port, or *) the API answers to besides localhost, 127.0.0.1,
    [::1], the listen address and the address a client connected to; others get 421."""
    allowed_origins: Annotated[list[str], NoDecode] = Field(default_factory=list)
    """Browser origins allowed to write and open streams besides the daemon's own and
    cors_origins (scheme://host[:port], or *); others get 403."""
    max_connections: Annotated[int, AfterValidator(_within(8, 1 << 20))] = 1024
    """Open HTTP/WebSocket connections at most; lowered to fit the file-descriptor limit."""
    max_connections_per_client: Annotated[int, AfterValidator(_within(1, 1 << 20))] = 256
    """Open connections at most from one client address."""
    header_timeout_s: Annotated[float, AfterValidator(_within(0.1, 3600.0))] = 10.0
    """A new connection that has not sent a complete request head in this time is closed."""
    keepalive_timeout_s: Annotated[float, AfterValidator(_within(0.1, 3600.0))] = 5.0
    """An idle keep-alive connection is closed after this time, seconds."""
    read_rate_limit_hz: Annotated[float, AfterValidator(_within(0.0, 1e6))] = 100.0
    """Reads (GET) per second served at once, all clients together; 0: no limit. Reads over
    it are delayed, and refused with 429 past read_max_wait_s; writes, /healthz, /metrics and
    the streams are never limited."""
    read_burst: Annotated[int, AfterValidator(_within(1, 1 << 20))] = 100
    """Reads above the rate allowed at once."""
    read_max_wait_s: Annotated[float, AfterValidator(_within(0.0, 60.0))] = 2.0
    """The longest a read is delayed before it is refused with 429, seconds."""
    uvloop: bool = False
    """Run the HTTP server on uvloop (installed with uvicorn[standard]) instead of asyncio's
    own loop; off by default: the request cost is in the application, and uvloop measured no
    faster (benchmarks/service_load.py --loops)."""
    max_body_bytes: PositiveInt = 1 << 20
    """Largest accepted HTTP request body, bytes."""
    nominal_parameters: FilePath | None = None
    """Parameter-set JSON used as nominal geometry; None: the shipped nominal (paper Table 1)."""
    stale_timeout_s: PositiveFloat = 0.5
    """Silence on the serial line after which the link counts as lost, seconds."""
    stream_rate_hz: RateHz = 1000
    """Sample rate requested from the arm, Hz."""
    temperature_report_interval_ms: Annotated[int, Field(ge=0, le=60000)] = 1000
    """TEMPERATURE report period asked of a protocol 1.1 arm, ms (0: ask for none)."""
    temperature_max_drift_k: PositiveFloat | None = None
    """Warn (and refuse triggers, see below) when a link's temperature is this far from the
    one the active set was calibrated at, K; None: no limit."""
    temperature_max_rate_k_per_min: PositiveFloat | None = None
    """Warn (and refuse triggers) while the temperature changes faster, K/min (warm-up)."""
    temperature_refuse_triggers: bool = False
    """Discard probe triggers while a temperature limit above is exceeded (else warn only)."""
    log_level: str = DEFAULT_LOG_LEVEL
    """DEBUG, INFO, WARNING, ERROR or CRITICAL."""
    ippdme_port: Port | None = None
    """TCP port of the I++ DME server (the standard is 1294); None: no I++ server."""
    ippdme_allow: Annotated[list[str], NoDecode] = Field(default_factory=list)
    """I++ clients allowed besides loopback: addresses or networks (10.0.0.5, 10.0.0.0/24)."""
    ippdme_host: str = "127.0.0.1"
    """Address the I++ DME server listens on; anything but loopback requires ippdme_allow."""
    point_outputs: Annotated[list[str], NoDecode] = Field(default_factory=list)
    """Generic point outputs: tcp://host:port (connect), tcp-listen://host:port, or a serial
    device; ?ijk=1 appends I,J,K to each X,Y,Z line."""

    @classmethod
    def settings_customise_sources(
        cls,
        settings_cls: type[BaseSettings],
        init_settings: PydanticBaseSettingsSource,
        env_settings: PydanticBaseSettingsSource,
        dotenv_settings: PydanticBaseSettingsSource,
        file_secret_settings: PydanticBaseSettingsSource,
    ) -> tuple[PydanticBaseSettingsSource, ...]:
        """load_settings reads the sources itself, so that it knows where each value came from."""
        return (init_settings,)

    @field_validator("emulator", mode="before")
    @classmethod
    def _emulator_is_a_table(cls, value: object) -> object:
        if isinstance(value, str | int | float):
            raise ValueError(
                "is a table of emulator options; to use the emulator set emulator.enabled "
                "([emulator] enabled = true, AACMM_EMULATOR__ENABLED=1 or --emulator)"
            )
        return value

    @field_validator("serial_device", "host")
    @classmethod
    def _not_blank(cls, value: str | None) -> str | None:
        if value is not None and not value.strip():
            raise ValueError("must not be empty")
        return value.strip() if value is not None else None

    @field_validator("api_token")
    @classmethod
    def _strong_token(cls, value: SecretStr | None) -> SecretStr | None:
        if value is None:
            return None
        token = value.get_secret_value()
        if len(token) < MIN_TOKEN_CHARS:
            raise ValueError(
                f"must be at least {MIN_TOKEN_CHARS} characters; make one with "
                "python3 -c 'import secrets; print(secrets.token_urlsafe(32))'"
            )
        if any(char.isspace() for char in token):
            raise ValueError("must not contain spaces (it is sent in an HTTP header)")
        return value

    @field_validator("host", mode="after")
    @classmethod
    def _token_for_network(cls, value: str, info: ValidationInfo) -> str:
        if "api_token" not in info.data:  # the token itself is invalid, and reported
            return value
        if info.data["api_token"] is None and not _is_loopback(value):
            raise ValueError(
                f"{value!r} is not a loopback address and no API token is set, so anyone on "
                "the network could write to the API: set AACMM_API_TOKEN (see INSTALL.md) or "
                "listen on 127.0.0.1"
            )
        return value

    @field_validator(
        "cors_origins",
        "allowed_origins",
        "allowed_hosts",
        "ippdme_allow",
        "point_outputs",
        mode="before",
    )
    @classmethod
    def _origins_from_text(cls, value: object) -> object:
        return _list_from_text(value)

    @field_validator("ippdme_allow")
    @classmethod
    def _allow_addresses(cls, value: list[str]) -> list[str]:
        for entry in value:
            try:
                ipaddress.ip_network(entry, strict=False)
            except ValueError:
                raise ValueError(
                    f"{entry!r} is not an IP address or network (10.0.0.5, 10.0.0.0/24)"
                ) from None
        return value

    @field_validator("point_outputs")
    @classmethod
    def _output_targets(cls, value: list[str]) -> list[str]:
        from aacmm_daemon.point_outputs import parse_target

        for text in value:
            parse_target(text)  # an OutputError is a ValueError with the explanation
        return value

    @field_validator("ippdme_host", mode="after")
    @classmethod
    def _allow_for_network(cls, value: str, info: ValidationInfo) -> str:
        value = value.strip()
        if not value:
            raise ValueError("must not be empty")
        allow = info.data.get("ippdme_allow", [None])
        if not allow and not _is_loopback(value):
            raise ValueError(
                f"{value!r} is not a loopback address and ippdme_allow is empty: I++ DME "
                "has no authentication, so list the inspection PCs allowed to connect "
                "(ippdme_allow, AACMM_IPPDME_ALLOW=10.0.0.5 or --ippdme-allow) or listen "
                "on 127.0.0.1"
            )
        return value

    @field_validator("allowed_hosts")
    @classmethod
    def _hosts(cls, value: list[str]) -> list[str]:
        for host in value:
            if not _HOST.fullmatch(host):
                raise ValueError(
                    f"{host!r} is not a host name: write name or name:port (an IPv6 address in "
                    "brackets), e.g. cmm-pc.local or 192.168.10.5:8780, or *"
                )
        return value

    @field_validator("cors_origins", "allowed_origins")
    @classmethod
    def _origins(cls, value: list[str]) -> list[str]:
        for origin in value:
            if not _ORIGIN.fullmatch(origin):
                raise ValueError(
                    f"{origin!r} is not an origin: write scheme://host[:port] with no path or "
                    "trailing slash, e.g. http://192.168.10.5:3000, or *"
                )
        return value

    @field_validator("log_level", mode="before")
    @classmethod
    def _level_name(cls, value: object) -> object:
        if not isinstance(value, str | int):
            return value
        return logging.getLevelName(parse_level(value))


def _is_loopback(host: str) -> bool:
    """Literal addresses and localhost only: no DNS at validation, whose answer may change."""
    if host.lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False
