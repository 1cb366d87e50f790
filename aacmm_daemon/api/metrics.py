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

from prometheus_client.core import CounterMetricFamily, GaugeMetricFamily, Metric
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


LABELS = frozenset({"state", "firmware", "protocol_version", "serial"})
"""Text fields exported as `aacmm_<source>_<field>{value="..."} 1`."""


def _numeric(value: Any) -> float | None:
    if isinstance(value, bool | int | float):
        return float(value)
    return None


class StatsCollector(Collector):
    """One metric family per stats field: `aacmm_<source>_<field>`.

    Numbers become counters (known monotone fields) or gauges; a mapping of numbers becomes
    one family labelled by `key`; the few descriptive text fields become info-style gauges.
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
            for field, raw in stats.items():
                metric = _family(f"aacmm_{source}_{field}", f"{source} {field}", field, raw)
                if metric is not None:
                    yield metric


def _family(name: str, doc: str, field: str, raw: Any) -> Metric | None:
    if field in LABELS and isinstance(raw, str):
        info = GaugeMetricFamily(name, doc, labels=["value"])
        info.add_metric([raw], 1.0)
        return info
    family_type = CounterMetricFamily if field in COUNTERS else GaugeMetricFamily
    if isinstance(raw, Mapping):
        labelled = family_type(name, doc, labels=["key"])
        for key, item in raw.items():
            value = _numeric(item)
            if value is not None:
                labelled.add_metric([str(key)], value)
        return labelled
    value = _numeric(raw)
    if value is None:
        return None
    family = family_type(name, doc)
    family.add_metric([], value)
    return family


def build_registry(sources: Mapping[str, StatsSource]) -> CollectorRegistry:
    """A registry of its own per app, so two apps in one process never share metrics."""
    registry = CollectorRegistry(auto_describe=False)
    registry.register(StatsCollector(sources))
    return registry
