"""Prometheus metrics read from the components' own counters at scrape time.

Nothing on the hot path increments a Prometheus object: the link, pipeline, store and
streams keep plain counters, and this collector turns whatever numeric fields their stats
report into metric families when /metrics is scraped. A counter field that appears later
(a new link statistic) is exported without touching this file.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterator, Mapping
from typing import Any

from prometheus_client.core import (
    CounterMetricFamily,
    GaugeMetricFamily,
    InfoMetricFamily,
    Metric,
)
from prometheus_client.registry import Collector, CollectorRegistry

log = logging.getLogger(__name__)

StatsSource = Callable[[], Mapping[str, Any]]

COUNTERS = frozenset(
    {
        "frames_received",
        "bytes_received",
        "bytes_discarded",
        "crc_errors",
        "length_errors",
        "unknown_types",
        "sequence_gaps",
        "reconnects",
        "frames",
        "naks",
        "timeouts",
        "events_delivered",
        "events_replayed",
        "events_lost",
        "overruns",
        "encoder_error_frames",
        "points_computed",
        "triggers_lost",
        "triggers_rejected",
        "duplicate_events",
        "device_overruns",
        "errors",
        "state_transitions",
        "points_published",
        "triggers_delivered",
        "sink_failures",
        "notify_errors",
        "subscriber_drops",
        "writes",
        "commits",
        "failed_jobs",
        "dropped_points",
        "unencodable_messages",
        "trigger_points",
        "triggers_without_session",
        "trigger_failures",
        "manual_points",
        "refused_connections",
        "evicted_connections",
        "header_timeouts",
        "descriptor_errors",
        "disk_full_errors",
        "reads_delayed",
        "reads_refused",
    }
)


INFO_FIELDS = ("firmware", "protocol_version", "serial")
"""Text fields gathered into one `aacmm_<source>_info{firmware=...,serial=...} 1`."""
STATE_FIELDS = frozenset({"state"})
"""Text fields exported as `aacmm_<source>_<field>{<field>="..."} 1`."""
MAPPING_LABELS = {"state_transitions": "transition"}
"""Label name of a mapping field's keys (`key` otherwise)."""
UNITS = (("_ms", "_seconds", 1e-3), ("_us", "_seconds", 1e-6), ("_s", "_seconds", 1.0))
UNITS += (("_ppm", "_ratio", 1e-6), ("_hz", "_hertz", 1.0))
"""Field suffixes turned into Prometheus base units: (suffix, metric suffix, scale)."""


def _numeric(value: Any) -> float | None:
    if isinstance(value, bool | int | float):
        return float(value)
    return None


def _base_unit(field: str) -> tuple[str, float]:
    """The metric name part of a stats field in base units, and the factor to get there."""
    for suffix, unit, scale in UNITS:
        if field.endswith(suffix):
            return field[: -len(suffix)] + unit, scale
    return field, 1.0


class StatsCollector(Collector):
    """One metric family per stats field: `aacmm_<source>_<field>` in base units.

    Numbers become counters (known monotone fields, `_total`) or gauges; a mapping of numbers
    becomes one family labelled by its keys; the descriptive text fields become one `_info`
    family per source and state-set gauges.
    """

    def __init__(self, sources: Mapping[str, StatsSource]) -> None:
        self._sources = dict(sources)

    def collect(self) -> Iterator[Metric]:
        for source, read in self._sources.items():
            try:
                stats = read()
            except Exception:
                log.exception("reading %s statistics for /metrics failed", source)
                continue
            info = {f: stats[f] for f in INFO_FIELDS if isinstance(stats.get(f), str)}
            if info:
                family = InfoMetricFamily(f"aacmm_{source}", f"{source}: {', '.join(info)}")
                family.add_metric([], info)
                yield family
            for field, raw in stats.items():
                if field in info:
                    continue
                metric = _family(f"aacmm_{source}_", f"{source} {field}", field, raw)
                if metric is not None:
                    yield metric


def _family(prefix: str, doc: str, field: str, raw: Any) -> Metric | None:
    if field in STATE_FIELDS and isinstance(raw, str):
        state = GaugeMetricFamily(prefix + field, doc, labels=[field])
        state.add_metric([raw], 1.0)
        return state
    family_type = CounterMetricFamily if field in COUNTERS else GaugeMetricFamily
    name, scale = _base_unit(field)
    if isinstance(raw, Mapping):
        labelled = family_type(prefix + name, doc, labels=[MAPPING_LABELS.get(field, "key")])
        for key, item in raw.items():
            value = _numeric(item)
            if value is not None:
                labelled.add_metric([str(key)], value * scale)
        return labelled
    value = _numeric(raw)
    if value is None:
        return None
    family = family_type(prefix + name, doc)
    family.add_metric([], value * scale)
    return family


def build_registry(sources: Mapping[str, StatsSource]) -> CollectorRegistry:
    """A registry of its own per app, so two apps in one process never share metrics."""
    registry = CollectorRegistry(auto_describe=False)
    registry.register(StatsCollector(sources))
    return registry
