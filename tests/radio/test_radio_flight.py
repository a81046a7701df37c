"""The paper's formation in real time through the simulated radio: delay, jitter, loss and a
follower's outage (real vehicle_sim, real relay and station processes over loopback UDP).

The short flights are judged over their settled part with the bounds the radio must keep:
formation under 3 cm with 20 +/- 10 ms and 10 % loss, a follower that loses its link for 2 s
back under the bound within 10 s of its return, one landed by its failsafe lost (these in
CI), and a 30 % lossy link flown without a failsafe (behind --runslow, as are the full 100 s
flights of `formation bench`'s radio table, gcs.bench.radio, judged by the mission's own
`expect` block over its second period).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from gcs.record.log_csv import load_log
from tests.helpers.flight import MISSIONS, fly, formation
from tests.helpers.graphs import graph_of, slots
from tests.helpers.graphs import mission as graph_mission

pytestmark = pytest.mark.serial  # real-time flights: alone on quiet cores

SETTLED_S = 15.0
"""Mission s after which the short flights are judged (converged from the ground by ~10 s)."""


def _mission(tmp_path: Path, link: dict, **changes: object) -> Path:
    data = yaml.safe_load((MISSIONS / "paper_lemniscate.yaml").read_text())
    data["clock"] = {"mode": "realtime"}
    data["link"] = link
    data.update(changes)
    path = tmp_path / "mission.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _errors_mm(out: Path) -> tuple[np.ndarray, dict[int, np.ndarray]]:
    log = load_log(out)
    return log["t"], {i: 1e3 * np.linalg.norm(log[f"a{i}_error"], axis=1) for i in (1, 2, 3)}


def test_jitter_loss_and_a_follower_outage(tmp_path: Path) -> None:
    """20 +/- 10 ms each way, 10 % loss on every link, and vehicle 2's link cut both ways for
    2 s from 10 s of mission time, with ``safety.link_loss: rejoin``: the station declares it
    out, flies the others on, records its hold as a failsafe, and brings it back (handed over
    from the attitude it holds with, gcs.control.handover); R1 and the leader never notice; R2 is
    back under the link's 3 cm within 10 s of its link's return (the paper's gains
    k_p = k_d = 1 close the gap its hold opened, about 0.6 m, with an envelope e^(-t/2)).
    Measured: R1 5-7 mm, leader 1.0 mm, R2 under 3 cm 6.7 s after the link's return."""
    link = {"delay_ms": 20, "jitter_ms": 10, "loss": 0.1, "seed": 3,
            "outages": [{"vehicle": 2, "at_s": 10.0, "duration_s": 2.0}]}
    out = tmp_path / "run"
    summary = fly(_mission(tmp_path, link, safety={"link_loss": "rejoin"}), out,
                  "--duration", "32", "--no-figures")
    assert summary["status"] == "finished", summary.get("reason")
    # the follower's own hold, recorded; nothing else
    assert [(f["vehicle"], f["text"]) for f in summary["failsafes"]] == [
        (2, "link lost: held")], summary["failsafes"]
    outages = summary["timing"]["link_outages"]
    assert [o["vehicle"] for o in outages] == [2], outages
    outage = outages[0]
    assert 1.0 < outage["back_t"] - outage["out_t"] < 2.5, outage  # 2 s, less the declaration
    # in formation again at the first heartbeat (1 Hz) that shows it armed in the mode; with
    # 10 % of them lost on the way back, one time in ten that is the second (1.98 s measured)
    # and one in a hundred the third (2.99 s measured once): bounded at the fourth
    assert outage["rejoined_t"] is not None and outage["rejoined_t"] - outage["back_t"] < 3.5
    stats = json.loads((out / "radio_stats.json").read_text())["relay"]
    cut = [pair["forward"]["lost_in_outage"] + pair["back"]["lost_in_outage"] for pair in stats]
    assert cut[0] == cut[2] == 0 and cut[1] > 100, cut  # ~2 s of 50 Hz each way
    t, err = _errors_mm(out)
    settled = t > SETTLED_S
    print({i: round(float(e[settled].max()), 2) for i, e in err.items()})
    assert err[3][settled].max() < 2.0
    assert err[1][settled].max() < 30.0
    # the outage was real: R2 was far from its slot after it, then back within 10 s
    assert err[2][(t > outage["back_t"]) & (t < outage["back_t"] + 5)].max() > 200.0
    rejoined = t > outage["back_t"] + 10.0
    assert rejoined.sum() > 350 and err[2][rejoined].max() < 30.0


def test_jitter_without_loss_keeps_the_followers_of_a_tree_in_formation(tmp_path: Path) -> None:
    """Two followers of the lemniscate's leader on slots 2.4-3.6 m away, 40 +/- 10 ms each
    way and no loss, for 30 s: their setpoints' stamps stay regular for dozens of ticks while
    the leader's samples they are computed from are of random age, and vehicle_sim's lead
    (vehicle_sim.setpoints.ARRIVAL_TOLERANCE) must not amplify that. Measured over 12-30 s:
    10.5-12.9 mm (4 flights), 9.5-13.4 mm without the link; 14-48 mm when the lead followed
    the stamps alone, which failed this bound in 2 of 3 flights."""
    rng = np.random.default_rng(0)
    slot = slots(3, rng)
    data = graph_mission(graph_of(3, [(3, 1), (3, 2)], slot), slot, 30.0)
    data["clock"] = {"mode": "realtime"}
    data["link"] = {"delay_ms": 40, "jitter_ms": 10}
    path = tmp_path / "tree.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    out = tmp_path / "run"
    summary = fly(path, out, "--no-figures")
    assert summary["status"] == "finished", summary.get("reason")
    log = load_log(out)
    settled = log["t"] >= 12.0
    worst = {i: float(1e3 * np.linalg.norm(log[f"a{i}_error"], axis=1)[settled].max())
             for i in (1, 2)}
    assert max(worst.values()) < 20.0, worst


def test_a_follower_landed_by_its_failsafe_in_an_outage_is_lost(tmp_path: Path) -> None:
    """Vehicles whose offboard-loss failsafe lands (``vehicle.params: {COM_OBL_RC_ACT: 4}``);
    vehicle 2's link cut from 4 s for 7 s: it lands and disarms itself on the ground, as PX4
    does. When its link returns it cannot rejoin and is lost at once; the others fly on to
    the end, and the run says so: status vehicle_lost, exit 1."""
    link = {"outages": [{"vehicle": 2, "at_s": 4.0, "duration_s": 7.0}]}
    mission = _mission(tmp_path, link, safety={"link_loss": "rejoin"},
                       vehicle={"params": {"COM_OBL_RC_ACT": 4}})
    out = tmp_path / "run"
    proc = formation("run", str(mission), "--out", str(out), "--quiet", "--duration", "15",
                     "--no-figures")
    assert proc.returncode == 1, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "vehicle_lost"
    assert proc.stderr.strip().splitlines()[-1].endswith("the others flew the mission to its end"
                                                         f"; record in {out}"), proc.stderr
    assert [x["vehicle"] for x in summary["safety"]["lost"]] == [2]
    events = (out / "events.log").read_text()
    assert "vehicle 2: given up, disarmed during its outage" in events, events
    t, err = _errors_mm(out)
    late = t > 12.0
    assert err[3][late].max() < 5.0 and err[1][late].max() < 30.0


# Behind --runslow for CI's time: CI flies the radio with 10 % loss in the outage flight above;
# the full 100 s flight at 30 % loss is in test_full_flight_through_the_radio.
@pytest.mark.slow
def test_thirty_percent_loss_flies_without_a_failsafe(tmp_path: Path) -> None:
    """30 % loss each way: the start-up commands get through by their resends and the flight
    ends as planned; the station's own expectations (leader 2 mm, formation 3 cm from 16 s)
    judge it. Measured: formation 5-10 mm, leader 1.0 mm."""
    expect = {"from_s": 16.0, "leader": {"max_mm": 2.0}, "formation": {"max_mm": 30.0}}
    out = tmp_path / "run"
    summary = fly(_mission(tmp_path, {"loss": 0.3, "seed": 1}, expect=expect), out,
                  "--duration", "22", "--no-figures")
    assert summary["status"] == "finished", summary.get("reason")
    assert summary["failsafes"] == [] and summary["timing"]["link_outages"] == []
    assert all(e["pass"] for e in summary["expectations"]), summary["expectations"]
    retries = sum(s["retries"] for s in summary["link_stats"].values())
    assert retries > 0  # the loss was real at start-up
    stats = json.loads((out / "radio_stats.json").read_text())["relay"]
    for pair in stats:
        for direction in ("forward", "back"):
            d = pair[direction]
            assert 0.25 < d["lost"] / d["received"] < 0.35


@pytest.mark.slow
@pytest.mark.parametrize(
    ("link", "formation_mm"),
    [
        ({"delay_ms": 20}, 10.0),
        ({"delay_ms": 20, "jitter_ms": 10, "loss": 0.1}, 30.0),
        ({"loss": 0.3}, 30.0),
        ({"outages": [{"vehicle": 2, "at_s": 30.0, "duration_s": 2.0}]}, 10.0),
    ],
    ids=["delay20", "jitter10_loss10", "loss30", "outage2s"],
)
def test_full_flight_through_the_radio(tmp_path: Path, link: dict, formation_mm: float
                                       ) -> None:
    """The whole paper mission (100 s) in real time through the radio, judged by its expect
    block over the second period (50-100 s): leader 1 mm, formation as required."""
    expect = {"leader": {"max_mm": 1.5}, "formation": {"max_mm": formation_mm},
              "min_separation_m": 1.0}
    safety = {"link_loss": "rejoin"} if "outages" in link else {}
    summary = fly(_mission(tmp_path, link, expect=expect, safety=safety), tmp_path / "run",
                  "--no-figures")
    assert summary["status"] == "finished", summary.get("reason")
    assert [f["vehicle"] for f in summary["failsafes"]] == ([2] if "outages" in link else [])
    assert all(e["pass"] for e in summary["expectations"]), summary["expectations"]
