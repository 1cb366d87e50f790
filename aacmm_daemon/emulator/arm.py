"""The emulated arm's firmware state: geometry, encoders, clock, motion, trigger and buttons.

No I/O and thread-safe: the port thread samples it while the API or a test moves it and
fires the trigger. The event ring belongs here, not to a connection, so re-requests work
across reconnects exactly as they would on a real arm that stays powered while unplugged.
"""

from __future__ import annotations

import math
import secrets
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence

import numpy as np

from aacmm_daemon.emulator.clock import DeviceClock, TimeSource
from aacmm_daemon.emulator.events import ArmEvent, ButtonEdge, LatchedProbe
from aacmm_daemon.emulator.motion import (
    JOINTS,
    HeldPose,
    JointStops,
    Motion,
    MotionError,
    PoseSequence,
    SmoothTrajectory,
    power_up_pose,
)
from aacmm_daemon.emulator.temperature import TemperatureProfile, WarmTruth
from aacmm_daemon.kinematics import ForwardModel, ParameterSet, paper_truth
from firmware_protocol import PROTOCOL_MAJOR, PROTOCOL_MINOR, Flag

DEFAULT_COUNTS_PER_REV = 1 << 24
DEFAULT_EVENT_RING = 1024
LAST_EVENT_ID = 0xFFFFFFFF
"""Event ids never wrap (SPEC section 11.2): the last id a boot can issue."""
_BUTTON_FLAGS = {1: Flag.BUTTON_1, 2: Flag.BUTTON_2}


class ArmConfigError(ValueError):
    """An emulated-arm setting no real arm could have."""


class EventIdsExhaustedError(ArmConfigError):
    """This boot has issued the last event id; only a new boot (a new arm) can trigger again."""


def _counts_per_rev(value: int | Sequence[int]) -> tuple[int, ...]:
    values = (value,) * JOINTS if isinstance(value, int) else tuple(value)
    if len(values) != JOINTS or not all(
        isinstance(v, int) and not isinstance(v, bool) and 2 <= v <= 0xFFFFFFFF for v in values
    ):
        raise ArmConfigError(
            f"counts per revolution must be {JOINTS} integers in 2..4294967295, got {value!r}"
        )
    return values


def _non_negative(value: float, what: str) -> float:
    if not math.isfinite(value) or value < 0:
        raise ArmConfigError(f"{what} must be zero or a positive number, got {value}")
    return float(value)


class EmulatedArm:
    """One powered-up arm. A new instance is a new boot (new ``boot_id``, event ids from 1).

    ``last_event_id`` is the id already issued in this boot (an arm triggered that often since
    power-up); its events have left the ring.
    """

    def __init__(
        self,
        truth: ParameterSet | None = None,
        *,
        seed: int = 0,
        counts_per_rev: int | Sequence[int] = DEFAULT_COUNTS_PER_REV,
        clock_hz: int = 1_000_000,
        clock_drift_ppm: float = 0.0,
        clock_offset_ticks: int = 0,
        time_source: TimeSource = time.monotonic,
        encoder_noise_counts: float = 0.0,
        reference_noise_mm: float = 0.0,
        serial: str | None = None,
        max_rate_hz: int = 1000,
        firmware_version: tuple[int, int, int] = (1, 0, 0),
        protocol_version: tuple[int, int] = (PROTOCOL_MAJOR, PROTOCOL_MINOR),
        boot_id: int | None = None,
        event_ring_size: int = DEFAULT_EVENT_RING,
        last_event_id: int = 0,
        initial_pose: Sequence[float] | None = None,
        temperature: TemperatureProfile | None = None,
    ) -> None:
        self.truth = paper_truth() if truth is None else truth
        self.stops = JointStops.of(self.truth)
        self.temperature = temperature
        self._warm = None if temperature is None else WarmTruth(self.truth, temperature)
        if self._warm is not None:
            self.truth = self._warm.truth
        self.seed = seed
        self.counts_per_rev = _counts_per_rev(counts_per_rev)
        try:
            self.clock = DeviceClock(
                clock_hz,
                drift_ppm=clock_drift_ppm,
                offset_ticks=clock_offset_ticks,
                time_source=time_source,
            )
        except ValueError as exc:
            raise ArmConfigError(str(exc)) from None
        self.encoder_noise_counts = _non_negative(encoder_noise_counts, "encoder noise (counts)")
        self.reference_noise_mm = _non_negative(reference_noise_mm, "reference noise (mm)")
        if not isinstance(max_rate_hz, int) or not 1 <= max_rate_hz <= 0xFFFF:
            raise ArmConfigError(f"maximum rate must be 1..65535 Hz, got {max_rate_hz!r}")
        if max_rate_hz > self.clock.hz:
            raise ArmConfigError(
                f"maximum rate {max_rate_hz} Hz exceeds the {self.clock.hz} Hz device clock: a "
                "sample period would be shorter than one tick (SPEC section 10)"
            )
        self.max_rate_hz = max_rate_hz
        self.serial = f"EMU-{seed % 10**8:08d}" if serial is None else serial
        if len(self.serial) > 16 or not all(" " <= ch <= "~" for ch in self.serial):
            raise ArmConfigError(f"serial number must be 1-16 printable ASCII, got {serial!r}")
        self.firmware_version = tuple(firmware_version)
        self.protocol_version = tuple(protocol_version)
        if not all(0 <= v <= 0xFF for v in (*self.firmware_version, *self.protocol_version)):
            raise ArmConfigError("firmware and protocol version numbers must be 0..255")
        # A restart with the same seed is still a new power-up: the host keys event ids by boot.
        self.boot_id = secrets.randbits(32) if boot_id is None else boot_id
        if not 0 <= self.boot_id <= 0xFFFFFFFF:
            raise ArmConfigError(f"boot id must be a u32, got {boot_id}")
        if event_ring_size < 1:
            raise ArmConfigError(f"event ring must hold at least one event, got {event_ring_size}")
        if isinstance(last_event_id, bool) or not isinstance(last_event_id, int):
            raise ArmConfigError(f"the last event id must be an integer, got {last_event_id!r}")
        if not 0 <= last_event_id <= LAST_EVENT_ID:
            raise ArmConfigError(
                f"the last event id must be 0..{LAST_EVENT_ID}, got {last_event_id}"
            )
        encoder_seed, reference_seed, trajectory_seed = np.random.SeedSequence(seed).spawn(3)
        self._encoder_rng = np.random.default_rng(encoder_seed)
        self._reference_rng = np.random.default_rng(reference_seed)
        self._trajectory_seed = int(trajectory_seed.generate_state(1)[0])
        self._cpr = np.array(self.counts_per_rev, dtype=np.int64)
        self._model = ForwardModel(self.truth)
        self._lock = threading.RLock()
        given = None if initial_pose is None else HeldPose(initial_pose).q_deg
        try:
            self._motion: Motion = HeldPose(power_up_pose(given, self.stops))
        except MotionError as exc:
            raise ArmConfigError(str(exc)) from None
        self._ring: deque[LatchedProbe] = deque(maxlen=event_ring_size)
        self._pending: deque[ArmEvent] = deque(maxlen=event_ring_size)
        self._last_event_id = last_event_id
        self._buttons = 0
        self._encoder_errors = 0
        self._error_code = 0
        self._wakers: list[Callable[[], None]] = []

    def __getstate__(self) -> dict[str, object]:
        """A copy for another process (``serve --emulator`` runs the arm in one of its own):
        the same boot, clock, motion and events; the lock and the wakers are this process's."""
        state = dict(self.__dict__)
        del state["_lock"], state["_wakers"]
        return state

    def __setstate__(self, state: dict[str, object]) -> None:
        self.__dict__.update(state)
        self._lock = threading.RLock()
        self._wakers = []

    # -- time ------------------------------------------------------------------------------
    def now(self) -> float:
        return self.clock.now()

    def device_ticks(self, host_monotonic: float) -> int:
        return self.clock.device_ticks(host_monotonic)

    def host_time(self, ticks: int) -> float:
        return self.clock.host_time(ticks)

    # -- motion ----------------------------------------------------------------------------
    def set_pose(self, q_deg: Sequence[float] | np.ndarray, where: str = "pose") -> None:
        """Hold a commanded pose (degrees) from now on; MotionError beyond the stops, its
        message starting with `where` (the option or field the pose came from)."""
        motion = HeldPose(q_deg)
        if self.stops is not None:
            self.stops.check(motion.q_deg, where)
        with self._lock:
            self._motion = motion

    def follow_trajectory(self, seed: int | None = None, *, speed: float = 1.0) -> None:
        """Sweep the workspace smoothly, within the stops; the same seed gives the same path
        (relative to now)."""
        chosen = self._trajectory_seed if seed is None else seed
        motion = SmoothTrajectory(chosen, self.now(), speed, self.stops)
        with self._lock:
            self._motion = motion

    def play_poses(
        self, poses: Sequence[Sequence[float]] | np.ndarray, dwell_s: float, move_s: float = 0.0
    ) -> PoseSequence:
        """Visit poses in order from now, holding each ``dwell_s``; returns the schedule.

        MotionError when one is beyond the stops. Within them, each pose is taken as the angle
        in its joint's range (a whole turn away reads alike), so gliding from one to the next
        stays within the stops too.
        """
        motion = PoseSequence(poses, dwell_s, self.now(), move_s)
        if self.stops is not None:
            motion = PoseSequence(self.stops.within(motion.poses), dwell_s, motion.start, move_s)
        with self._lock:
            self._motion = motion
        return motion

    @property
    def motion(self) -> Motion:
        with self._lock:
            return self._motion

    def q_deg_at(self, t: float) -> np.ndarray:
        """True joint angles (degrees) at host instant ``t``, before encoder quantisation."""
        return self.motion.at(t)

    def q_deg(self) -> np.ndarray:
        return self.q_deg_at(self.now())

    # -- encoders --------------------------------------------------------------------------
    def counts_for(self, q_deg: np.ndarray) -> np.ndarray:
        """Exact encoder counts, round(q/360*cpr) mod cpr, for (6,) or (N, 6) degrees."""
        q = np.asarray(q_deg, dtype=float)
        return np.mod(np.rint(q / 360.0 * self._cpr), self._cpr).astype(np.int64)

    def _read_counts(self, q_deg: np.ndarray) -> np.ndarray:
        if self.encoder_noise_counts == 0.0:
            return self.counts_for(q_deg)
        q = np.asarray(q_deg, dtype=float)
        noise = self._encoder_rng.normal(0.0, self.encoder_noise_counts, size=q.shape)
        return np.mod(np.rint(q / 360.0 * self._cpr + noise), self._cpr).astype(np.int64)

    def _flags(self) -> int:
        flags = self._encoder_errors << 8
        for button, flag in _BUTTON_FLAGS.items():
            if self._buttons & (1 << (button - 1)):
                flags |= flag
        return flags

    def sample(self, ticks: np.ndarray) -> tuple[np.ndarray, int]:
        """Encoder counts (N, 6) and the shared flags at device instants ``ticks`` (N,)."""
        hosts = self.clock.host_times(ticks)
        with self._lock:
            q = self._motion.at_many(hosts)
            return self._read_counts(q), self._flags()

    # -- reference instrument ---------------------------------------------------------------
    def true_point(self, at: float | None = None) -> np.ndarray:
        """(3,) mm: where the probe tip really is, as a reference instrument reports it."""
        when = self.now() if at is None else at
        q = self.q_deg_at(when)
        point = np.array(self.model_at(when).point_deg(q))
        if self.reference_noise_mm:
            with self._lock:
                point += self._reference_rng.normal(0.0, self.reference_noise_mm, size=3)
        return point

    # -- temperature --------------------------------------------------------------------------
    def temperatures_c(self, at: float | None = None) -> tuple[float, ...] | None:
        """Each sensor's reading (°C) at host instant `at`; None without a profile."""
        if self._warm is None:
            return None
        ticks = self.device_ticks(self.now() if at is None else at) - self.clock.offset_ticks
        return self._warm.readings(ticks / self.clock.hz)

    def model_at(self, at: float) -> ForwardModel:
        """The true geometry at the temperature of host instant `at`."""
        readings = self.temperatures_c(at)
        return self._model if readings is None or self._warm is None else self._warm.model(readings)

    # -- trigger, buttons, faults ------------------------------------------------------------
    def trigger(self, at: float | None = None) -> int:
        """Latch counts and device time at this instant; returns the new event id.

        Raises ``EventIdsExhaustedError`` once the boot has issued id 2^32 - 1: a real arm
        would have to reset, and the trigger is lost.
        """
        with self._lock:
            if self._last_event_id >= LAST_EVENT_ID:
                raise EventIdsExhaustedError(
                    f"the emulated arm has issued event id {LAST_EVENT_ID}, the last one a boot "
                    "may use (SPEC section 11.2): restart the emulator (a new boot) to trigger "
                    "again; this trigger is lost"
                )
            instant = self.now() if at is None else float(at)
            q = self._motion.at(instant)
            counts = self._read_counts(q)
            self._last_event_id += 1
            event = LatchedProbe(
                event_id=self._last_event_id,
                ticks=self.clock.device_ticks(instant),
                host_time=instant,
                counts=tuple(int(c) for c in counts),
                flags=self._flags() | Flag.PROBE_CONTACT,
                q_deg=tuple(float(v) for v in q),
            )
            self._ring.append(event)
            self._pending.append(event)
        self._wake()
        return event.event_id

    def press(self, button: int) -> None:
        self._set_button(button, True)

    def release(self, button: int) -> None:
        self._set_button(button, False)

    def _set_button(self, button: int, down: bool) -> None:
        if button not in _BUTTON_FLAGS:
            raise ArmConfigError(f"the arm has buttons 1 and 2, got {button!r}")
        bit = 1 << (button - 1)
        with self._lock:
            new = self._buttons | bit if down else self._buttons & ~bit
            if new == self._buttons:
                return
            self._buttons = new
            self._pending.append(ButtonEdge(self.clock.ticks_now(), new, bit))
        self._wake()

    @property
    def buttons(self) -> int:
        with self._lock:
            return self._buttons

    def set_encoder_error(self, joint: int, active: bool = True) -> None:
        """Make joint 1..6 report an encoder error (flag bits 8..13) until cleared."""
        if not isinstance(joint, int) or not 1 <= joint <= JOINTS:
            raise ArmConfigError(f"joints are numbered 1..{JOINTS}, got {joint!r}")
        bit = 1 << (joint - 1)
        with self._lock:
            errors = self._encoder_errors
            self._encoder_errors = errors | bit if active else errors & ~bit
        self._wake()

    @property
    def encoder_error_mask(self) -> int:
        with self._lock:
            return self._encoder_errors

    def set_error_code(self, code: int) -> None:
        """Raise (nonzero) or clear (0) a firmware fault: STATUS.error_code; sampling stops."""
        if not isinstance(code, int) or not 0 <= code <= 0xFFFF:
            raise ArmConfigError(f"a firmware error code is a u16, got {code!r}")
        with self._lock:
            self._error_code = code
        self._wake()

    @property
    def error_code(self) -> int:
        with self._lock:
            return self._error_code

    # -- event ring, used by the device engine ----------------------------------------------
    @property
    def last_event_id(self) -> int:
        with self._lock:
            return self._last_event_id

    def take_pending(self) -> list[ArmEvent]:
        """Events not yet sent, oldest first; they are then the caller's to send."""
        with self._lock:
            events = list(self._pending)
            self._pending.clear()
            return events

    def held_events(self, first: int, count: int) -> tuple[list[LatchedProbe], bool]:
        """Held probe events with ids in [first, first+count) and whether an issued one is gone."""
        with self._lock:
            last_wanted = min(first + count - 1, self._last_event_id)
            held = [e for e in self._ring if first <= e.event_id <= last_wanted]
            oldest = self._ring[0].event_id if self._ring else self._last_event_id + 1
            gone = count > 0 and first <= last_wanted and first < oldest
            return held, gone

    def add_waker(self, waker: Callable[[], None]) -> None:
        """``waker()`` is called (outside the lock) whenever something needs sending."""
        with self._lock:
            self._wakers.append(waker)

    def remove_waker(self, waker: Callable[[], None]) -> None:
        with self._lock:
            if waker in self._wakers:
                self._wakers.remove(waker)

    def _wake(self) -> None:
        with self._lock:
            wakers = list(self._wakers)
        for waker in wakers:
            waker()
