"""Argument checks shared by the modules: each error names the argument and the allowed range."""

import math
import numbers

from tutorial_lib.errors import ArgumentError


def check_range(name, value, low, high, low_open=False, high_open=False):
    """Raise ``ArgumentError`` unless ``low <= value <= high`` (ends open on request)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ArgumentError(f"{name} must be a number, got {value!r}") from None
    too_low = v <= low if low_open else v < low
    too_high = v >= high if high_open else v > high
    if math.isnan(v) or too_low or too_high:
        left = "(" if low_open else "["
        right = ")" if high_open else "]"
        raise ArgumentError(f"{name} must be in {left}{low}, {high}{right}, got {value!r}")
    return v


def check_positive_int(name, value, minimum=1):
    """Raise ``ArgumentError`` unless ``value`` is an integer ``>= minimum``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise ArgumentError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def check_choice(name, value, choices):
    """Raise ``ArgumentError`` unless ``value`` is one of ``choices``."""
    if value not in choices:
        raise ArgumentError(f"{name} must be one of {list(choices)}, got {value!r}")
    return value
