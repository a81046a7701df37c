"""The ArduCopter SITL binary named by $ARDUPILOT_SITL, and the mark that skips a test without
it."""

from __future__ import annotations

import os

import pytest

from gcs.sitl.ardupilot import ENV_ARDUPILOT

BINARY = os.environ.get(ENV_ARDUPILOT, "")
HAVE_BINARY = bool(BINARY) and os.access(BINARY, os.X_OK)
needs_sitl = pytest.mark.skipif(
    not HAVE_BINARY,
    reason=f"no ArduCopter SITL binary: set {ENV_ARDUPILOT} to an arducopter built for SITL",
)
