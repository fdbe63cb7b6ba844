"""Wheel speeds to the B2's CV units: written once for the driver and the offline robot."""

import math

from guide_drivers.stella_b2.protocol import CV_MAX


def cv_limit(max_wheel_radps: float, gear_ratio: float) -> int:
    """Largest CV magnitude that stays within max_wheel_radps at the wheel (and CV_MAX)."""
    return min(CV_MAX, int(math.floor(max_wheel_radps * gear_ratio + 1e-9)))


def wheel_to_cv(wheel_radps: float, gear_ratio: float, sign: int = 1,
                limit_cv: int = CV_MAX) -> int:
    """Return the CV field for a wheel speed: gear ratio, sign, rounding, then the clamp.

    The clamp comes last, on the wire value, so that no scaling or sign can carry a
    speed past the limit.
    """
    value = int(round(wheel_radps * gear_ratio * sign))
    return max(-limit_cv, min(limit_cv, value))
