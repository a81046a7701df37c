"""formation animate: an MP4 and a GIF of a real run folder (the live page's flight), with
the frames and timing the options ask for."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import imageio_ffmpeg
import numpy as np
import pytest
from PIL import Image

from gcs.cli import main
from tests.helpers.flight import formation
from tests.helpers.live_run import DURATION


@pytest.fixture(scope="module")
def run_dir(live_run: dict[str, Any]) -> Path:
    """The flight of the live page's tests (conftest)."""
    return Path(live_run["run_dir"])


def test_an_mp4_has_the_frames_the_speed_and_rate_ask_for(run_dir: Path) -> None:
    out = run_dir / "flight.mp4"
    proc = formation("animate", str(run_dir), "--fps", "5", "--playback", "10", "--width", "5",
                     "--dpi", "64")
    assert proc.returncode == 0, proc.stderr
    frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(out))
    assert frames == float(DURATION) / 10 * 5 + 1  # t = 0, 2, 4, ... s of mission time
    assert seconds == pytest.approx(frames / 5, abs=0.05)


def test_a_gif_moves_with_the_formation(run_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "flight.gif"
    assert main(["animate", str(run_dir), "--gif", "--out", str(tmp_path), "--fps", "5",
                 "--playback", "20", "--width", "4", "--dpi", "50"]) == 0
    with Image.open(out) as gif:
        assert gif.n_frames == math.ceil(float(DURATION) / 20 * 5) + 1
        assert gif.info["duration"] == 200  # ms per frame at 5 fps
        first = np.asarray(gif.convert("RGB"), dtype=float)
        gif.seek(gif.n_frames - 1)
        last = np.asarray(gif.convert("RGB"), dtype=float)
    assert first.shape == (150, 200, 3)  # 4 x 3 in at 50 dpi
    assert np.mean(np.abs(first - last)) > 1.0  # the agents took off and flew


def test_not_a_run_folder_is_one_line(tmp_path: Path,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    for command in ("animate", "view"):
        assert main([command, str(tmp_path)]) == 2
        err = capsys.readouterr().err
        assert err.strip().count("\n") == 0 and "not a run folder" in err
