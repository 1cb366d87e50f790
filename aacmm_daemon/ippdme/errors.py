"""The errors of I++ DME 1.4.3 section 8.2: number, default severity, and the exact text.

Clients and the conformance parsers compare the text and the severity with this table, so
they are copied character for character (including the spec's capitalisation).
"""

from __future__ import annotations

ERRORS: dict[int, tuple[int, str]] = {
    0: (0, "Buffer full"),
    1: (2, "Illegal tag"),
    2: (2, "No space at pos. 6"),
    6: (2, "Transaction aborted (Use ClearAllErrors to Continue)"),
    7: (3, "Illegal character"),
    8: (3, "Protocol error"),
    500: (3, "Emergency stop"),
    501: (3, "Unsupported command"),
    502: (3, "Incorrect arguments"),
    503: (9, "Controller communications failure"),
    504: (1, "Argument out of range"),
    505: (3, "Argument not recognized"),
    506: (3, "Argument not supported"),
    507: (3, "Illegal command"),
    508: (3, "Bad context"),
    509: (3, "Bad argument"),
    510: (3, "Bad property"),
    511: (3, "Error processing method"),
    512: (1, "No daemons are active"),
    513: (2, "Daemon does not exist"),
    514: (2, "Use ClearAllErrors to continue"),
    515: (2, "Daemon already exists"),
    1000: (3, "Machine in error state"),
    1007: (3, "Theta out of range"),
    1010: (2, "Vector has no norm"),
    1011: (2, "Unable to move"),
    1502: (3, "Tool not found"),
    1503: (3, "Tool not defined"),
}

BUFFER_FULL = 0
ILLEGAL_TAG = 1
NO_SPACE = 2
TRANSACTION_ABORTED = 6
ILLEGAL_CHARACTER = 7
PROTOCOL_ERROR = 8
UNSUPPORTED_COMMAND = 501
INCORRECT_ARGUMENTS = 502
CONTROLLER_FAILURE = 503
OUT_OF_RANGE = 504
ARGUMENT_NOT_SUPPORTED = 506
ILLEGAL_COMMAND = 507
BAD_CONTEXT = 508
BAD_ARGUMENT = 509
BAD_PROPERTY = 510
ERROR_PROCESSING = 511
NO_DAEMONS = 512
NO_SUCH_DAEMON = 513
USE_CLEAR_ALL_ERRORS = 514
DAEMON_EXISTS = 515
MACHINE_IN_ERROR = 1000
THETA_OUT_OF_RANGE = 1007
NO_NORM = 1010
UNABLE_TO_MOVE = 1011
TOOL_NOT_FOUND = 1502
TOOL_NOT_DEFINED = 1503


class DmeError(Exception):
    """An error response for the command being executed; `method` fills the F3 field."""

    def __init__(self, code: int, method: str = "") -> None:
        if code not in ERRORS:
            raise ValueError(f"I++ DME defines no error {code:04d} in this server's table")
        super().__init__(f"{code:04d} {ERRORS[code][1]}")
        self.code = code
        self.method = method

    @property
    def severity(self) -> int:
        return ERRORS[self.code][0]


def error_line(tag: str, code: int, cause: str) -> str:
    """`tag ! Error(F1, F2, "F3", "Text")`; F3 names the cause (printable, no double quote)."""
    severity, text = ERRORS[code]
    cause = "".join(c if " " <= c <= "~" and c != '"' else "'" for c in cause[:200]) or "Server"
    return f'{tag} ! Error({severity}, {code:04d}, "{cause}", "{text}")'
