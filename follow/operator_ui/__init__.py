"""The operator page: the app's own web server with live frames, state and commands."""

from follow.operator_ui.access import AccessPolicy, ControlLease, OperatorUiError
from follow.operator_ui.params import ParamInput, param_inputs
from follow.operator_ui.server import OperatorServer, PageView

__all__ = [
    "AccessPolicy",
    "ControlLease",
    "OperatorServer",
    "OperatorUiError",
    "PageView",
    "ParamInput",
    "param_inputs",
]
