"""Which probe events this host owns and has delivered, per device boot, and what to re-request.

A boot is named by (serial, boot_id) (SPEC section 11.2, protocol 1.1): two arms may happen
to draw the same ``boot_id``, and one replacing the other must not have its events taken for
duplicates of the first's.

Event ids count up from 1 per boot, in time order. SPEC section 11.2: a host owns the events
of a boot from its first contact with it, the device clock ``T0`` of its first CLOCK reply
from that boot; events latched before are nobody's (the arm was used while no daemon ran)
and are neither delivered nor reported lost. A boot this host already knows (from this run,
or from the store through ``known``) has its ``T0`` in the past: every id after the highest
delivered one is owned; with none delivered yet, its stored ``T0`` still tells which of the
events it replays are owned.

Per boot the ledger keeps four numbers and a set: ids up to ``floor`` are settled (not
owned, or already reported lost); ``lowest`` is the lowest owned id seen and ``highest`` the
highest delivered; ``missing`` holds owned ids below ``highest`` not yet delivered. Ids
between ``floor`` and ``lowest`` are unplaced: they matter only if a frame may have been lost
since ``T0`` (``suspect``), and are then requested from the top down until one turns out to
predate ``T0``. The ledger outlives connections, so a replug to the same boot resumes.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass, field

log = logging.getLogger(__name__)

RESEND_COUNT = 65535
"""Ids asked for per RESEND_EVENTS "after the ones it has" (SPEC section 11.3)."""

PLACE_COUNT = 32
"""Unplaced ids below the lowest owned one asked for at a time (the minimum ring)."""

LAST_EVENT_ID = 0xFFFFFFFF

KnownBoot = int | tuple[int | None, int | None]
"""A boot's durable record: the highest delivered id, or (T0 ticks, highest delivered id)."""

BootKey = tuple[str, int]
"""A boot: (the arm's serial, its boot_id)."""


def boot_name(boot: BootKey) -> str:
    """How logs and errors name a boot: ``arm SERIAL boot 5ec01d01``."""
    serial, boot_id = boot
    return f"arm {serial or '(no serial)'} boot {boot_id:08x}"


@dataclass(slots=True)
class _Boot:
    t0: int | None = None
    floor: int = 0
    lowest: int = 0
    highest: int = 0
    missing: set[int] = field(default_factory=set)
    suspect: bool = False

    @property
    def met(self) -> bool:
        """Whether this host has a record of the boot: its T0 is known or in the past."""
        return self.t0 is not None or self.lowest > 0

    def first_lacking(self) -> int:
        if self.missing:
            return min(self.missing)
        return self.highest + 1 if self.lowest else self.floor + 1

    def unplaced(self) -> range:
        return range(self.floor + 1, self.lowest) if self.lowest else range(0)


class EventLedger:
    """Exactly-once bookkeeping of (boot_id, event_id); not thread-safe (reader thread)."""

    def __init__(self, known: Mapping[BootKey, KnownBoot] | None = None) -> None:
        self._boots: dict[BootKey, _Boot] = {}
        for (serial, boot_id), record in (known or {}).items():
            t0, highest = (None, record) if isinstance(record, int) else record
            if highest is not None:
                boot = _Boot(t0=t0, lowest=1, highest=int(highest))
            elif t0 is not None:
                boot = _Boot(t0=int(t0))  # met, nothing delivered: every id may be owned
            else:
                continue
            self._boots[(str(serial), int(boot_id))] = boot
        self.duplicates = 0
        self.lost = 0
        self.not_owned = 0

    def connected(self, key: BootKey) -> int | None:
        """A device of boot ``key`` is connected: the first id to re-request, or None.

        None for a boot met for the first time (SPEC section 16 step 4). Missing ids of any
        other boot of the same arm can never come back (it has rebooted): they are counted
        lost. Another arm's boots wait for that arm.
        """
        for other, boot in self._boots.items():
            if other != key and other[0] == key[0]:
                self._settle(other, boot, "the arm has rebooted since")
        boot = self._boots.setdefault(key, _Boot())
        if not boot.met:
            return None
        if not boot.lowest:
            boot.suspect = True  # owned events may have come and gone while disconnected
        return self._request(boot.first_lacking())

    def contact(self, key: BootKey, ticks: int) -> bool:
        """The first CLOCK reply of this connection read ``ticks``: T0 if the boot is new.

        True when it was first contact, which the host should record before owning events.
        """
        boot = self._boots.setdefault(key, _Boot())
        if boot.met:
            return False
        boot.t0 = ticks
        log.info("first contact with %s at device clock %d", boot_name(key), ticks)
        return True

    def accept(self, key: BootKey, event_id: int, ticks: int) -> tuple[bool, bool]:
        """(deliver it, something is now wanted) for an event latched at device ``ticks``."""
        boot = self._boots.setdefault(key, _Boot())
        if event_id <= boot.floor:
            self.not_owned += 1
            return False, False
        if not boot.lowest or event_id < boot.lowest:
            if boot.t0 is not None and ticks < boot.t0:
                # Latched before first contact: neither it nor any lower id is this host's.
                boot.floor = event_id
                boot.missing = {i for i in boot.missing if i > event_id}
                self.not_owned += 1
                return False, False
            return True, self._owned_below(boot, event_id)
        if event_id > boot.highest:
            gap = event_id > boot.highest + 1
            boot.missing.update(range(boot.highest + 1, event_id))
            boot.highest = event_id
            return True, gap
        if event_id in boot.missing:
            boot.missing.discard(event_id)
            return True, False
        self.duplicates += 1
        return False, False

    @staticmethod
    def _owned_below(boot: _Boot, event_id: int) -> bool:
        """An owned event below every owned one so far: every id above it is owned too."""
        if not boot.lowest:
            boot.highest = event_id
            if not boot.suspect:  # no frame lost since T0: every owned event came live
                boot.floor = event_id - 1
        else:
            boot.missing.update(range(event_id + 1, boot.lowest))
        boot.lowest = event_id
        return bool(boot.missing) or (boot.suspect and len(boot.unplaced()) > 0)

    def frames_lost(self, key: BootKey) -> int | None:
        """Frames went missing (a SEQ gap): the first id to re-request, or None for now.

        With nothing known of the boot's ids since T0 there is nothing to anchor a request
        (asking from id 1 would replay every event from before T0); the unplaced ids are then
        asked for once the next owned event shows where they end.
        """
        boot = self._boots.get(key)
        if boot is None:
            return None
        if not boot.lowest:
            boot.suspect = True
            return self._request(boot.floor + 1) if boot.floor else None
        return self._request(boot.first_lacking())

    def wanted(self, key: BootKey) -> tuple[int, int] | None:
        """(first id, count) still to request for this boot, or None when nothing is."""
        boot = self._boots.get(key)
        if boot is None:
            return None
        if boot.missing:
            return min(boot.missing), RESEND_COUNT
        unplaced = boot.unplaced()
        if boot.suspect and unplaced:
            first = max(unplaced.start, unplaced.stop - PLACE_COUNT)
            return first, unplaced.stop - first
        if boot.lowest:
            boot.suspect = False
        return None

    def gone(self, key: BootKey, first: int, count: int, oldest_held: int | None) -> int:
        """The arm said an id in [first, first+count) has left its ring: those are lost.

        ``oldest_held`` is the lowest id it replayed for that request (its ring is the most
        recent events, so everything below it is gone); with no replay at all every missing
        id in the range is gone. Returns how many were counted lost.
        """
        boot = self._boots.get(key)
        if boot is None:
            return 0
        limit = first + count if oldest_held is None else min(oldest_held, first + count)
        lost = sorted(i for i in boot.missing if first <= i < limit)
        boot.missing.difference_update(lost)
        self._lose(key, lost, "the arm no longer holds them")
        # The ring keeps the newest events, so every unplaced id below the limit is gone too.
        unplaced = boot.unplaced()
        ids = list(range(unplaced.start, min(limit, unplaced.stop)))
        if boot.suspect and ids:
            boot.floor = ids[-1]
            self._lose(key, ids, "the arm no longer holds them; they may predate T0")
            return len(lost) + len(ids)
        return len(lost)

    def _settle(self, key: BootKey, boot: _Boot, why: str) -> None:
        """Nothing more will come of this boot: what is missing or unplaced is lost."""
        self._lose(key, sorted(boot.missing), why)
        boot.missing.clear()
        if boot.suspect and boot.unplaced():
            ids = list(boot.unplaced())
            boot.floor = boot.lowest - 1
            self._lose(key, ids, f"{why}; they may predate T0")
        boot.suspect = False

    @staticmethod
    def _request(first: int) -> int | None:
        return first if first <= LAST_EVENT_ID else None

    def _lose(self, key: BootKey, ids: list[int], why: str) -> None:
        if not ids:
            return
        self.lost += len(ids)
        shown = ", ".join(str(i) for i in ids[:10]) + (" ..." if len(ids) > 10 else "")
        log.error(
            "%d probe trigger(s) of %s were never received and are lost (%s): event ids %s",
            len(ids),
            boot_name(key),
            why,
            shown,
        )
