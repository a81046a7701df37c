"""The mission's ``signing:`` block: MAVLink 2 signing between the station and its vehicles.

The key itself never appears in a mission, a record or a command line: the block names a
file that holds it or an environment variable, and the run folder's ``mission.yaml`` keeps
only that name. With a key, the station signs everything it sends and accepts only signed
frames (but HEARTBEAT and RADIO_STATUS, which the spec lets stay unsigned), spawned
simulated vehicles get the same key, and replayed or forged frames are rejected
(`mavwire.signing`).
"""

from __future__ import annotations

import os
from pathlib import Path

from pydantic import Field, model_validator

from gcs.strict import Strict
from mavwire.signing import key_from_text


class SigningConfig(Strict):
    """Where the 32-byte key comes from: exactly one of ``key_file`` and ``key_env``; its text
    is 64 hex digits or a passphrase (hashed with SHA-256, as MAVProxy does)."""

    key_file: str | None = Field(
        None, description="File holding the key (relative to the working directory)."
    )
    key_env: str | None = Field(None, description="Environment variable holding the key.")

    @model_validator(mode="after")
    def _one_source(self) -> SigningConfig:
        if (self.key_file is None) == (self.key_env is None):
            raise ValueError("give exactly one of key_file and key_env")
        return self

    def key(self) -> bytes:
        """The secret; ValueError (one line, naming the source, never the key) when absent."""
        if self.key_env is not None:
            text = os.environ.get(self.key_env)
            if text is None:
                raise ValueError(f"signing.key_env: the environment has no {self.key_env}")
            where = f"signing.key_env {self.key_env}"
        else:
            assert self.key_file is not None
            try:
                text = Path(self.key_file).read_text()
            except OSError as exc:
                raise ValueError(f"signing.key_file {self.key_file}: {exc.strerror}") from None
            where = f"signing.key_file {self.key_file}"
        try:
            return key_from_text(text)
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from None
