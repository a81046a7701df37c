"""The results table of `formation run`: the window in its header, values rounded to what
they mean, columns aligned with missing values, the expectations' lines."""

from __future__ import annotations

from gcs.view.results import expectation_lines, millimetres, results_lines

SUMMARY = {
    "evaluation_span_s": [50.0, 100.0],
    "per_agent": {
        "1": {"role": "follower", "convergence_time_5cm_s": 6.0, "convergence_time_1cm_s": None,
              "rms_error_mm": 1055.617, "max_error_mm": 4.5632, "max_error_mm_run": 1500.2,
              "final_error_mm": 0.004211},
        "3": {"role": "leader", "convergence_time_5cm_s": 17.183, "convergence_time_1cm_s": 9.24,
              "rms_error_mm": 0.3412, "max_error_mm": None},
    },
}


def test_errors_are_rounded_to_three_significant_digits() -> None:
    assert [millimetres(v) for v in (1055.617, 105.5, 10.55, 4.5632, 0.5412, 0.004211)] == [
        "1056 mm", "106 mm", "10.6 mm", "4.56 mm", "0.541 mm", "0.0042 mm"]
    assert millimetres(None) == millimetres(float("nan")) == "-"


def test_the_header_names_the_window_and_the_columns_align() -> None:
    lines = results_lines(SUMMARY)
    assert lines[0] == "errors over 50.0-100.0 s; convergence over the whole flight"
    head, r1, r3 = lines[1:]
    assert head.split("  ")[0] == "agent"
    assert r1.split() == ["R1", "follower", "6.00", "s", "-", "1056", "mm", "4.56", "mm"]
    assert r3.split() == ["R3", "leader", "17.18", "s", "9.24", "s", "0.341", "mm", "-"]
    # every column ends where its header ends (numbers right-aligned under it)
    for title in ("error < 5 cm from", "error < 1 cm from", "RMS error", "max error"):
        end = head.index(title) + len(title)
        assert r1[end - 1] != " " and r3[end - 1] != " ", (title, r1, r3)
        assert len(r1) <= len(head) and len(r3) <= len(head)


def test_verbose_adds_the_whole_flight_and_the_final_error() -> None:
    head, r1 = results_lines(SUMMARY, verbose=True)[1:3]
    assert head.endswith("max error (flight)  final error")
    assert r1.endswith("1500 mm    0.0042 mm")


def test_expectation_lines_say_ok_violated_or_not_judged() -> None:
    lines = expectation_lines([
        {"expectation": "formation.max_mm", "bound": 10.0, "measured": 4.5632, "unit": "mm",
         "pass": True},
        {"expectation": "leader.max_mm", "bound": 1.0, "measured": None, "unit": "mm",
         "pass": None},
        {"expectation": "min_separation_m", "bound": 1.0, "measured": 0.8123, "unit": "m",
         "pass": False},
    ])
    assert lines == [
        "expect formation.max_mm <= 10 mm: measured 4.56 mm (ok)",
        "expect leader.max_mm <= 1 mm: measured - (not judged)",
        "expect min_separation_m >= 1 m: measured 0.812 m (VIOLATED)",
    ]
