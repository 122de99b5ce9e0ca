"""Generic relay-loop analysis: Tsypkin locus, limit cycles, Filippov simulation.

Nothing in this sub-package knows about castors; it works on a :class:`RelaySystem`.
"""
from .system import RelaySystem, as_relay_system, parse_coefficients, tf_relay_system

__all__ = ["RelaySystem", "as_relay_system", "parse_coefficients", "tf_relay_system"]
