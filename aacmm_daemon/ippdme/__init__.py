"""I++ DME server: the text protocol inspection software uses to talk to a measuring machine.

`syntax` parses command lines, `errors` holds the spec's error table, `protocol` is the
per-connection state machine (lines in, response lines out, no I/O), `state` what a client has
set up, `commands` the methods it answers, `csy` the coordinate systems, `tooling` the tool
properties, `server` the asyncio TCP server the daemon runs and `arm` its machine.
Written to I++ DME 1.4.3 for a manual (hand-guided) machine: an articulated arm.
"""

from aacmm_daemon.ippdme.machine import Hit, Machine, Tool
from aacmm_daemon.ippdme.protocol import DME_VERSION, ProtocolSession

__all__ = ["DME_VERSION", "Hit", "Machine", "ProtocolSession", "Tool"]
