"""``touchteleop check control --json`` as a user runs it: one short episode, figures on the last line.

No targets are asserted here (the controller tests own those); this checks the command's
contract: it runs headless, the JSON object carries the documented keys, the figures are
finite numbers and the true stiffness is the one asked for.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest

KEYS = ("k_true", "k_est", "k_err_pct", "peak_force_n", "settle_s", "rms_force_err_n", "max_force_err_n",
        "contact_losses", "align_err_deg_static", "align_err_deg_sliding", "max_torque_nm",
        "max_torque_rate_nm_s")


@pytest.mark.timeout(120)
def test_check_control_json_on_a_soft_flat_surface() -> None:
    cmd = [sys.executable, "-m", "touchteleop", "check", "control", "--surface", "flat", "--stiffness", "600",
           "--speed", "0.04", "--hold", "1.0", "--stroke", "0.02", "--json"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=110)
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = proc.stdout.strip().splitlines()
    assert "true stiffness" in proc.stdout  # the human table comes first
    result = json.loads(lines[-1])
    assert result["error"] is None
    for key in KEYS:
        assert key in result, key
    assert result["k_true"] == pytest.approx(600.0)
    for key in KEYS:
        if key == "settle_s" and result[key] is None:
            continue  # null = not inside +-5 % at the end of the hold: a measured figure, not a fault
        assert isinstance(result[key], (int, float)) and math.isfinite(result[key]), (key, result[key])
    assert result["scenario"]["speed_m_s"] == pytest.approx(0.04)
