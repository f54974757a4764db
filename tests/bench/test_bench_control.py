"""``bench control``'s bookkeeping on rows it did not have to run: adaptive vs fixed, and the envelope's cells."""

from __future__ import annotations

from touchteleop.bench.control import adaptive_vs_fixed
from touchteleop.bench.envelope import PANELS, STIFFNESSES, envelope_cases, status


def _row(driver: str, k: float, rms: float | None, overshoot: float = 1.0, **extra) -> dict:
    case = {"surface": "flat", "stiffness_n_per_m": k, "speed_m_s": 0.05, "delay_ms": 5.0, "driver": driver}
    return {"case": case, "error": None, "rms_force_err_n": rms, "overshoot_pct": overshoot, **extra}


def test_adaptive_vs_fixed_counts_rows_and_names_the_lost_ones() -> None:
    rows = [_row("adaptive", 500.0, 0.02), _row("fixed", 500.0, 0.50),
            _row("adaptive", 3000.0, 0.05), _row("fixed", 3000.0, 0.04),  # fixed better here
            _row("adaptive", 50000.0, 0.10, 2.0), _row("fixed", 50000.0, 0.30, 1.0),  # adaptive overshoots more
            _row("fixed", 10000.0, 0.1)]  # no adaptive row: not compared
    c = adaptive_vs_fixed(rows)
    assert c["rows"] == 3 and c["at_least_as_good"] == 1
    assert {x["k_n_per_m"] for x in c["lost"]} == {3000.0, 50000.0}
    assert c["extremes"]["softest"]["adaptive_better_rms"] == 1
    assert c["extremes"]["stiffest"]["k_n_per_m"] == 50000.0
    assert c["extremes"]["stiffest"]["rms_median_n"] == {"adaptive": 0.10, "fixed": 0.30}


def test_an_unfinished_fixed_row_counts_against_fixed() -> None:
    rows = [_row("adaptive", 500.0, 0.02), {**_row("fixed", 500.0, None), "error": "no regulated contact"}]
    assert adaptive_vs_fixed(rows)["at_least_as_good"] == 1


def test_envelope_cells_cover_every_panel_once_per_driver() -> None:
    cases = envelope_cases()
    per_driver = {d: [c for c in cases if c["driver"] == d] for d in ("adaptive", "fixed")}
    assert len(per_driver["adaptive"]) == len(per_driver["fixed"])
    for _, _, key, values, base in PANELS:
        for k in STIFFNESSES:
            for v in values:
                assert any(c.get(key) == v and c["stiffness_n_per_m"] == k and c["surface"] == base["surface"]
                           for c in per_driver["adaptive"])


def test_envelope_status_separates_lost_from_missed() -> None:
    ok = {"error": None, "contact_losses": 0, "pass": True, "targets": {"overshoot_pct": {"pass": True}}}
    assert status(ok) == "ok"
    assert status({**ok, "pass": False}) == "miss"
    assert status({**ok, "contact_losses": 2}) == "lost"
    assert status({**ok, "pass": False, "targets": {"overshoot_pct": {"pass": False}}}) == "lost"
    assert status({"error": "no regulated contact", "pass": False}) == "lost"
