"""The MAVLink 2 dialect the companion speaks (pymavlink's generated ``common``)."""

import os

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

__all__ = ["mavlink"]
