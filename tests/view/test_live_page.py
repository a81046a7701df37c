"""The live view in a real headless browser: the page shows the agents where the station put
them (its state against log.csv), the run's end, a replay that plays and scrubs; and a page
that never reads does not change a lockstep flight (same log.csv, byte for byte)."""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from gcs.record.log_csv import load_log
from gcs.view.flight_pace import flight_pace
from tests.helpers.browser import CHROMIUM, Browser
from tests.helpers.flight import MISSIONS, formation
from tests.helpers.live_run import ARTIFACTS, DURATION, STATE, start_formation

needs_browser = pytest.mark.skipif(
    CHROMIUM is None, reason="no Chromium (apt-get install chromium, or set $CHROMIUM)")


def _row(log: dict[str, np.ndarray], t: float) -> int:
    k = int(np.argmin(np.abs(log["t"] - t)))
    assert abs(log["t"][k] - t) < 5e-4, (t, log["t"][k])
    return k


def _assert_matches_record(state: dict[str, Any], log: dict[str, np.ndarray]) -> None:
    """The page's agents are the record's at the page's time, to its 0.1 mm rounding."""
    k = _row(log, state["t"])
    assert [a["id"] for a in state["agents"]] == log["agents"].tolist()
    for agent in state["agents"]:
        i = agent["id"]
        shown = np.array([agent["x"], agent["y"], agent["z"]])
        np.testing.assert_allclose(shown, log[f"a{i}_position"][k], atol=6e-5)
        np.testing.assert_allclose(agent["ref"], log[f"a{i}_reference"][k], atol=6e-5)
        e_mm = 1000 * np.linalg.norm(log[f"a{i}_error"][k])
        assert abs(agent["error_mm"] - e_mm) < 1e-3


@needs_browser
def test_the_page_shows_the_agents_where_the_station_reports(live_run: dict[str, Any]) -> None:
    mid = live_run["mid"]
    assert mid, "the page never showed the formation flying"
    log = load_log(live_run["run_dir"])
    _assert_matches_record(mid, log)
    assert mid["t"] < log["t"][-1]  # seen during the flight, not after it
    assert live_run["screenshot"].stat().st_size > 10_000


@needs_browser
def test_the_page_shows_how_the_run_ended(live_run: dict[str, Any]) -> None:
    end = live_run["end"]
    assert end, "the page did not show the run's final status"
    log = load_log(live_run["run_dir"])
    assert end["t"] <= log["t"][-1] + 1e-9
    _assert_matches_record(end, log)
    assert "armed" in live_run["events"]  # events.log lines reach the page as they happen


def test_a_page_that_never_reads_does_not_change_the_flight(live_run: dict[str, Any],
                                                            tmp_path: Path) -> None:
    assert live_run["exit"] == 0
    assert live_run["stalled_pending"] > 0  # it was served, and left the stream unread
    plain = tmp_path / "plain"
    proc = formation("run", str(MISSIONS / "paper_lemniscate.yaml"), "--duration", DURATION,
                     "--no-figures", "--quiet", "--out", str(plain))
    assert proc.returncode == 0, proc.stderr
    with_page = (live_run["run_dir"] / "log.csv").read_bytes()
    assert with_page == (plain / "log.csv").read_bytes()
    assert with_page.count(b"\n") == 1 + 50 * int(DURATION) + 1


@needs_browser
def test_the_replay_plays_and_scrubs(live_run: dict[str, Any], tmp_path: Path) -> None:
    run_dir = live_run["run_dir"]
    log = load_log(run_dir)
    proc, url, _ = start_formation("view", str(run_dir))
    browser = Browser(str(CHROMIUM), tmp_path / "profile")
    try:
        page = browser.open(url)
        first = browser.wait_for(page, f"{STATE} && {STATE}.mode === 'replay' && {STATE}", 30)
        assert first, "the replay page did not draw"
        assert first["t"] == pytest.approx(log["t"][0], abs=1e-3)
        assert first["frames"] == pytest.approx(20 * float(DURATION), abs=2)  # 20 Hz frames
        # scrubbing to 60 % of the record shows that instant of the record
        browser.evaluate(page, "(() => { const s = document.getElementById('scrub'); "
                               "s.value = 600; s.dispatchEvent(new Event('input')); })()")
        target = log["t"][0] + 0.6 * (log["t"][-1] - log["t"][0])
        shown = browser.wait_for(page, f"Math.abs({STATE}.t - {target}) < 0.06 && {STATE}", 5)
        assert shown, browser.evaluate(page, f"{STATE}.t")
        _assert_matches_record(shown, log)
        # playing at 8x moves mission time on at about 8 s per second (from 10 % of the
        # record: 3.4 s of play ahead, so a slow page on a loaded machine does not reach the
        # end and stop before it is read)
        browser.evaluate(page, "(() => { const s = document.getElementById('scrub'); "
                               "s.value = 100; s.dispatchEvent(new Event('input')); })()")
        start = log["t"][0] + 0.1 * (log["t"][-1] - log["t"][0])
        shown = browser.wait_for(page, f"Math.abs({STATE}.t - {start}) < 0.06 && {STATE}", 5)
        assert shown, browser.evaluate(page, f"{STATE}.t")
        browser.evaluate(page, "(() => { const s = document.getElementById('speed'); "
                               "s.value = '8'; s.dispatchEvent(new Event('change')); "
                               "document.getElementById('play').click(); })()")
        t0, w0 = shown["t"], time.monotonic()
        time.sleep(1.0)
        now = browser.evaluate(page, STATE)
        rate = (now["t"] - t0) / (time.monotonic() - w0)
        assert now["playing"] and 3.0 < rate < 8.5, rate
        browser.evaluate(page, "document.getElementById('play').click()")  # pause
        paused = browser.evaluate(page, f"{STATE}.t")
        time.sleep(0.3)
        assert browser.evaluate(page, f"{STATE}.t") == paused
        browser.screenshot(page, ARTIFACTS / "replay_view.png")
        status = json.loads(browser.evaluate(page, "JSON.stringify(S.status)"))
        assert status["phase"] == "finished"
        # the real-time factor is the flight's own (the tlog's), not the whole run's
        pace = flight_pace(run_dir, int(log["leader"]))
        assert pace is not None and status["flight_pace"] == pytest.approx(pace)
        shown_rtf = browser.evaluate(page, "document.getElementById('rtf').textContent")
        assert shown_rtf.startswith(f"{pace['factor']:.2f} (recorded flight: ")
        assert pace["factor"] > log["t"][-1] / status["wall_time_s"]
    finally:
        browser.close()
        proc.terminate()
        proc.wait(10)
    assert proc.returncode == 130  # SIGTERM stops the server like Ctrl-C


_VERDICTS = ("[...document.querySelectorAll('#reason div')].map((d) => "
             "[d.className, getComputedStyle(d).color, d.textContent])")


@needs_browser
def test_the_replay_colours_each_expectation_by_its_verdict(live_run: dict[str, Any],
                                                            tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    shutil.copytree(live_run["run_dir"], run_dir)
    summary = json.loads((run_dir / "summary.json").read_text())
    # the 30 s flight: its error bounds (from 50 s) not judged, its separation held; one
    # more, violated, as a flight that broke a bound would have it
    assert [e["pass"] for e in summary["expectations"]] == [None, None, True]
    summary["expectations"].append({"expectation": "formation.rms_mm", "bound": 0.5,
                                    "measured": 2.25, "unit": "mm", "pass": False})
    (run_dir / "summary.json").write_text(json.dumps(summary))
    proc, url, _ = start_formation("view", str(run_dir))
    browser = Browser(str(CHROMIUM), tmp_path / "profile")
    try:
        page = browser.open(url)
        assert browser.wait_for(page, f"{STATE} && {STATE}.mode === 'replay'", 30)
        shown = browser.evaluate(page, _VERDICTS)
        browser.screenshot(page, ARTIFACTS / "replay_verdicts.png")
    finally:
        browser.close()
        proc.terminate()
        proc.wait(10)
    grey, green, red = "rgb(119, 119, 119)", "rgb(27, 122, 27)", "rgb(187, 0, 0)"
    assert [(cls, colour) for cls, colour, _ in shown] == [
        ("unjudged", grey), ("unjudged", grey), ("ok", green), ("bad", red)]
    assert shown[0][2] == "expect leader.max_mm <= 1 mm: - (not judged)"
    assert shown[2][2].startswith("expect min_separation_m >= 1 m: 1.1")
    assert shown[3][2] == "expect formation.rms_mm <= 0.5 mm: 2.250 (VIOLATED)"


@pytest.mark.serial  # a real-time flight, its tick timing: alone on quiet cores
@needs_browser
def test_in_real_time_the_page_shows_the_clock_and_the_station_timing(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    proc, url, _ = start_formation("run", str(MISSIONS / "paper_lemniscate.yaml"), "--clock",
                                   "realtime", "--duration", "5", "--no-figures", "--quiet",
                                   "--live", "--out", str(run_dir))
    browser = Browser(str(CHROMIUM), tmp_path / "profile")
    try:
        page = browser.open(url)
        shown = browser.wait_for(page, f"{STATE} && {STATE}.t > 3 && {STATE}.rtf && {STATE}", 60)
        assert proc.wait(120) in (0, 1)
    finally:
        browser.close()
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
    assert shown, "the page never showed the real-time flight"
    assert 0.8 < shown["rtf"] < 1.2  # mission s per wall s, over the page's last second
    late, age, compute = shown["tick"]  # the tick's lateness, telemetry age, compute, ms
    assert 0 <= late < 20 and 0 <= age < 100 and 0 < compute < 20
    log = load_log(run_dir)
    _assert_matches_record(shown, log)
    k = _row(log, shown["t"])
    assert log["compute_ms"][k] == pytest.approx(compute, abs=1e-3)
