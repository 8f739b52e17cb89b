"""The CAN definition layer: a DBC (cantools), the CAN binding of a spec to it, the checks of
the binding, the bus load of its message set, and the Python frame codec. It sits beside the
frontend: it reads the IR and never imports a backend, the simulator or the CLI."""

from .ak_mit import AkRanges
from .binding import load_can_binding, message_loads
from .busload import LOAD_LIMIT, MessageLoad, format_load, frame_bits, load, max_rate_hz
from .codec import CanBinding, CanStatus, DecodedFrame, Frame
from .dbc import Dbc, load_dbc

__all__ = [
    "LOAD_LIMIT",
    "AkRanges",
    "CanBinding",
    "CanStatus",
    "Dbc",
    "DecodedFrame",
    "Frame",
    "MessageLoad",
    "format_load",
    "frame_bits",
    "load",
    "load_can_binding",
    "load_dbc",
    "max_rate_hz",
    "message_loads",
]
