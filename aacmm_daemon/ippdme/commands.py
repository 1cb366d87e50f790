"""The methods this server answers, each a function of the connection's state and the
command: it returns the data lines (and warnings) of the transaction or raises `DmeError`.

Transaction framing, error states and session rules are `protocol`'s; here is only what each
method means on a hand-guided arm.
"""

from __future__ import annotations

from collections.abc import Callable

from aacmm_daemon.ippdme import csy as csys
from aacmm_daemon.ippdme.errors import (
    ARGUMENT_NOT_SUPPORTED,
    BAD_ARGUMENT,
    CONTROLLER_FAILURE,
    DAEMON_EXISTS,
    ERROR_PROCESSING,
    ERRORS,
    INCORRECT_ARGUMENTS,
    NO_DAEMONS,
    NO_SUCH_DAEMON,
    OUT_OF_RANGE,
    THETA_OUT_OF_RANGE,
    TOOL_NOT_DEFINED,
    TOOL_NOT_FOUND,
    UNABLE_TO_MOVE,
    DmeError,
)
from aacmm_daemon.ippdme.machine import Hit, MachineError, Tool
from aacmm_daemon.ippdme.reports import (
    HIT_ITEMS,
    POSITION_ITEMS,
    format_items,
    number,
    numbers,
    report_items,
)
from aacmm_daemon.ippdme.state import MIN_REPORT_INTERVAL_S, MoveDaemon, SessionState
from aacmm_daemon.ippdme.syntax import Command, Enum, EventTag, Property, Text
from aacmm_daemon.ippdme.tooling import enumerate_properties

MOTION = (
    "GoTo",
    "PtMeas",
    "AlignTool",
    "AlignPart",
    "CenterPart",
    "TiltCenterPart",
    "TiltPart",
    "LockAxis",
    "ReQualify",
    "ScanOnCircle",
    "ScanOnCircleHint",
    "ScanOnLine",
    "ScanOnLineHint",
    "ScanUnknown",
    "ScanUnknownHint",
)
"""Methods that move the machine: a hand-guided arm answers 1011 'Unable to move'."""


Result = list[str | DmeError]
Handler = Callable[[SessionState, Command], Result]


def _no_args(cmd: Command) -> None:
    if cmd.args:
        raise DmeError(INCORRECT_ARGUMENTS, cmd.method)


def _text_arg(cmd: Command) -> str:
    if len(cmd.args) != 1 or not isinstance(cmd.args[0], Text):
        raise DmeError(INCORRECT_ARGUMENTS, cmd.method)
    return cmd.args[0].value


def _enum_arg(cmd: Command, count: int = 1) -> str:
    if len(cmd.args) != count or not isinstance(cmd.args[0], Enum):
        raise DmeError(INCORRECT_ARGUMENTS, cmd.method)
    return cmd.args[0].value


def _nothing(state: SessionState, cmd: Command) -> Result:
    _no_args(cmd)
    return []


def _data(text: str) -> Callable[[SessionState, Command], Result]:
    def handler(state: SessionState, cmd: Command) -> Result:
        _no_args(cmd)
        return [text]

    return handler


def enable_user(state: SessionState, cmd: Command) -> Result:
    _no_args(cmd)
    if not state.user_enabled:
        state.user_enabled, state.user_enabled_at = True, state.clock()
    return []


def disable_user(state: SessionState, cmd: Command) -> Result:
    _no_args(cmd)
    state.user_enabled = False
    return []


def is_user_enabled(state: SessionState, cmd: Command) -> Result:
    _no_args(cmd)
    return [f"IsUserEnabled({int(state.user_enabled)})"]


def on_pt_meas_report(state: SessionState, cmd: Command) -> Result:
    state.hit_report = report_items(cmd.args, HIT_ITEMS, cmd.method)
    return []


def position(state: SessionState, method: str) -> Hit:
    hit = state.machine.position()
    if hit is None:
        raise DmeError(CONTROLLER_FAILURE, method)
    return hit


def get(state: SessionState, cmd: Command) -> Result:
    items = report_items(cmd.args, POSITION_ITEMS, cmd.method)
    return [format_items(items, position(state, cmd.method), state.csy, None)]


def on_move_report(state: SessionState, cmd: Command) -> Result:
    if state.daemons:
        raise DmeError(DAEMON_EXISTS, cmd.method)
    interval = distance = None
    warnings: Result = []
    rest = []
    for arg in cmd.args:
        if isinstance(arg, Property) and arg.name in ("Time", "Dis"):
            if len(arg.values) != 1 or (arg.name == "Time" and interval is not None):
                raise DmeError(INCORRECT_ARGUMENTS, cmd.method)
            if arg.name == "Dis" and distance is not None:
                raise DmeError(INCORRECT_ARGUMENTS, cmd.method)
            value = arg.values[0]
            if value < 0:
                raise DmeError(BAD_ARGUMENT, cmd.method)
            if arg.name == "Time":
                if value < MIN_REPORT_INTERVAL_S:
                    value = MIN_REPORT_INTERVAL_S
                    warnings.append(DmeError(OUT_OF_RANGE, cmd.method))
                interval = value
            else:
                distance = value
        else:
            rest.append(arg)
    if interval is None and distance is None:
        raise DmeError(INCORRECT_ARGUMENTS, cmd.method)
    items = report_items(rest, POSITION_ITEMS, cmd.method)
    state.daemons[cmd.tag] = MoveDaemon(cmd.tag, items, interval, distance)
    return warnings


def stop_daemon(state: SessionState, cmd: Command) -> Result:
    if len(cmd.args) != 1 or not isinstance(cmd.args[0], EventTag):
        raise DmeError(INCORRECT_ARGUMENTS, cmd.method)
    if state.daemons.pop(cmd.args[0].value, None) is None:
        raise DmeError(NO_SUCH_DAEMON, cmd.method)
    return []


def stop_all_daemons(state: SessionState, cmd: Command) -> Result:
    _no_args(cmd)
    if not state.daemons:
        return [DmeError(NO_DAEMONS, cmd.method)]
    state.daemons.clear()
    return []


def get_error_info(state: SessionState, cmd: Command) -> Result:
    if len(cmd.args) != 1 or not isinstance(cmd.args[0], float):
        raise DmeError(INCORRECT_ARGUMENTS, cmd.method)
    code = cmd.args[0]
    if code != int(code) or int(code) not in ERRORS:
        raise DmeError(BAD_ARGUMENT, cmd.method)
    return [f'"{ERRORS[int(code)][1]}"']


def enum_tools(state: SessionState, cmd: Command) -> Result:
    _no_args(cmd)
    return [f'"{tool.name}"' for tool in state.machine.tools()]


def _tool_named(state: SessionState, name: str) -> Tool | None:
    return next((t for t in state.machine.tools() if t.name == name), None)


def find_tool(state: SessionState, cmd: Command) -> Result:
    state.found = _tool_named(state, _text_arg(cmd))
    if state.found is None:
        raise DmeError(TOOL_NOT_FOUND, cmd.method)
    return []


def change_tool(state: SessionState, cmd: Command) -> Result:
    name = _text_arg(cmd)
    try:
        tool = state.machine.change_tool(name)
    except KeyError:
        raise DmeError(TOOL_NOT_FOUND, cmd.method) from None
    except MachineError:
        raise DmeError(ERROR_PROCESSING, cmd.method) from None
    state.tools.reset(tool.name)
    state.force_reports()
    return []


def get_change_tool_action(state: SessionState, cmd: Command) -> Result:
    """A probe is changed by hand, where the arm is: MoveMan at the current position."""
    if _tool_named(state, _text_arg(cmd)) is None:
        raise DmeError(TOOL_NOT_FOUND, cmd.method)
    x, y, z = state.csy.point(position(state, cmd.method).xyz_mm)
    return [f"ChangeToolAction(MoveMan, X({number(x)}), Y({number(y)}), Z({number(z)}))"]


def _pointer(state: SessionState, arg: Property, method: str) -> tuple[Tool | None, list[str]]:
    head, *path = arg.name.split(".")
    if head == "Tool":
        return state.machine.active_tool(), path
    if head == "FoundTool":
        return state.found, path
    raise DmeError(BAD_ARGUMENT, method)


def get_prop(state: SessionState, cmd: Command) -> Result:
    if not cmd.args:
        raise DmeError(INCORRECT_ARGUMENTS, cmd.method)
    parts = []
    for arg in cmd.args:
        if not isinstance(arg, Property) or arg.values:
            raise DmeError(INCORRECT_ARGUMENTS, cmd.method)
        tool, path = _pointer(state, arg, cmd.method)
        if path == ["Alignment"]:
            parts.append(f"{arg.name}({_alignment(state, arg.name, cmd.method)})")
        else:
            parts.append(f"{arg.name}({state.tools.get(tool, path, cmd.method)})")
    return [", ".join(parts)]


def _alignment(state: SessionState, name: str, method: str) -> str:
    """The active tool's shaft direction now (away from the surface, as in AlignTool): the
    live point's ijk in the selected coordinate system."""
    if name != "Tool.Alignment":
        raise DmeError(BAD_ARGUMENT, method)
    if state.machine.active_tool() is None:
        raise DmeError(TOOL_NOT_DEFINED, method)
    return numbers(state.csy.direction(position(state, method).ijk))


def set_prop(state: SessionState, cmd: Command) -> Result:
    if not cmd.args:
        raise DmeError(INCORRECT_ARGUMENTS, cmd.method)
    warnings: Result = []
    for arg in cmd.args:
        if not isinstance(arg, Property) or len(arg.values) != 1:
            raise DmeError(INCORRECT_ARGUMENTS, cmd.method)
        tool, path = _pointer(state, arg, cmd.method)
        warning = state.tools.set(tool, path, arg.values[0], cmd.method)
        if warning is not None:
            warnings.append(warning)
    return warnings


def enum_prop(state: SessionState, cmd: Command) -> Result:
    if len(cmd.args) != 1 or not isinstance(cmd.args[0], Property) or cmd.args[0].values:
        raise DmeError(INCORRECT_ARGUMENTS, cmd.method)
    _, path = _pointer(state, cmd.args[0], cmd.method)
    return list(enumerate_properties(path, cmd.method == "EnumAllProp", cmd.method))


def _csy_name(cmd: Command, name: str) -> str:
    if name in csys.UNSUPPORTED:
        raise DmeError(ARGUMENT_NOT_SUPPORTED, cmd.method)
    if name not in csys.SELECTABLE:
        raise DmeError(BAD_ARGUMENT, cmd.method)
    return name


def set_coord_system(state: SessionState, cmd: Command) -> Result:
    state.csy.select(_csy_name(cmd, _enum_arg(cmd)))
    state.force_reports()
    return []


def get_coord_system(state: SessionState, cmd: Command) -> Result:
    _no_args(cmd)
    return [f"CoordSystem({state.csy.selected})"]


def _chain_name(cmd: Command, name: str) -> str:
    if _csy_name(cmd, name) == "MachineCsy":
        raise DmeError(BAD_ARGUMENT, cmd.method)
    return name


def get_csy_transformation(state: SessionState, cmd: Command) -> Result:
    name = _chain_name(cmd, _enum_arg(cmd))
    return [f"GetCsyTransformation({', '.join(map(number, state.csy.transforms[name].values()))})"]


def set_csy_transformation(state: SessionState, cmd: Command) -> Result:
    name = _chain_name(cmd, _enum_arg(cmd, 7))
    values = cmd.args[1:]
    if not all(isinstance(v, float) for v in values):
        raise DmeError(INCORRECT_ARGUMENTS, cmd.method)
    try:
        transform = csys.Transform.make(*values)  # type: ignore[arg-type]
    except ValueError:
        raise DmeError(THETA_OUT_OF_RANGE, cmd.method) from None
    state.csy.set(name, transform)
    state.force_reports()
    return []


def unable_to_move(state: SessionState, cmd: Command) -> Result:
    raise DmeError(UNABLE_TO_MOVE, cmd.method)


COMMANDS: dict[str, Handler] = {
    "Home": _nothing,
    "IsHomed": _data("IsHomed(1)"),
    "EnableUser": enable_user,
    "DisableUser": disable_user,
    "IsUserEnabled": is_user_enabled,
    "OnPtMeasReport": on_pt_meas_report,
    "OnMoveReportE": on_move_report,
    "GetMachineClass": _data("GetMachineClass(CartCMM)"),
    "Get": get,
    "StopDaemon": stop_daemon,
    "StopAllDaemons": stop_all_daemons,
    "GetErrorInfo": get_error_info,
    "EnumTools": enum_tools,
    "FindTool": find_tool,
    "ChangeTool": change_tool,
    "SetTool": change_tool,
    "GetChangeToolAction": get_change_tool_action,
    "GetProp": get_prop,
    "GetPropE": get_prop,
    "SetProp": set_prop,
    "EnumProp": enum_prop,
    "EnumAllProp": enum_prop,
    "SetCoordSystem": set_coord_system,
    "GetCoordSystem": get_coord_system,
    "GetCsyTransformation": get_csy_transformation,
    "SetCsyTransformation": set_csy_transformation,
    **dict.fromkeys(MOTION, unable_to_move),
}
