"""The bar's live status in headless Chromium: the first contact's phases in words with their
progress, a force gauge on a fixed scale with the target marked, the slow-simulation notice and the curve governor's."""

from __future__ import annotations

import math
import time

import pytest
from browser import ImageCamera, Touch

TABLET = {"width": 1180, "height": 820}
FIRST_CONTACT = ["finding the surface", "aligning", "measuring stiffness", "in contact"]
SAMPLE = """() => {
  const m = document.querySelector('[data-testid=mode]');
  const num = (id, f) => parseFloat(f(document.getElementById(id)));
  return [m.dataset.phase, m.dataset.progress, m.textContent, num('force-text', (e) => e.textContent),
          num('force-bar', (e) => e.style.width), num('force-target', (e) => e.style.left)];
}"""


@pytest.fixture
def page(browser, server):
    ctx = browser.new_context(viewport=TABLET, has_touch=True)
    pg = ctx.new_page()
    pg.goto(server.page_url)
    pg.wait_for_function("Number(document.querySelector('[data-testid=view]').dataset.frameId) > 3", timeout=30000)
    yield pg
    ctx.close()


def test_first_contact_shows_its_phases_in_words_with_progress_on_a_fixed_gauge(page, server):
    cfg = server.config()
    full_n, target_n = cfg["page"]["force_gauge_max_n"], cfg["contact"]["target_force_n"]
    cam = ImageCamera(cfg["camera"])
    box = page.locator("[data-testid=view]").bounding_box()
    u, v = cam.project(server.state()["ee"])
    touch = Touch(page)
    touch.start([(box["x"] + u * box["width"], box["y"] + v * box["height"], 1)])  # a touch on the tool
    samples = []
    deadline = time.monotonic() + 180  # 5.6 s of simulated time, however slow the machine runs it
    try:
        while time.monotonic() < deadline:
            samples.append(page.evaluate(SAMPLE))
            if samples[-1][0] == "in contact":
                break
            time.sleep(0.05)
    finally:
        touch.end()
    phases = [s[0] for s in samples]
    seen = [p for k, p in enumerate(phases) if p in FIRST_CONTACT and (k == 0 or phases[k - 1] != p)]
    assert seen == [p for p in FIRST_CONTACT if p in seen] and seen[0] == FIRST_CONTACT[0], seen
    assert "measuring stiffness" in seen and seen[-1] == "in contact", seen
    for phase in FIRST_CONTACT[:3]:
        progress = [float(s[1]) for s in samples if s[0] == phase]
        assert progress == sorted(progress), f"{phase}: progress went back {progress}"
        if progress:
            pct = math.floor(100 * progress[-1] + 0.5)  # as the page's Math.round: halves up, not to even
            assert f"{pct} %" in [s[2] for s in samples if s[0] == phase][-1]
    ramp = [float(s[1]) for s in samples if s[0] == "measuring stiffness"]
    assert ramp and ramp[-1] > 0.5, ramp  # seen well into the ramp
    for _, _, _, force, width, mark in samples:
        assert mark == pytest.approx(100 * target_n / full_n, abs=0.01)  # the target stays marked where it is
        assert width == pytest.approx(min(100.0, 100 * force / full_n), abs=0.6)  # one scale for every force
    peak = max(s[3] for s in samples)
    assert peak > target_n, "the ramp's force above F* is shown above the mark"


def run_bar_status(browser, server, script: str) -> dict:
    """status.js alone on a bare page: ``script`` (JS statements; ``status``, a configured BarStatus, and
    ``config`` in scope) feeds it states and returns what it read."""
    ctx = browser.new_context()
    page = ctx.new_page()
    page.goto(server.page_url)  # the token's cookie, for the module
    page.goto(server.url + "/healthz")
    try:
        return page.evaluate("""async (config) => {
          document.body.innerHTML = `<span id="mode"><span class="words"></span><span class="pct"></span></span>
            <span id="force-bar"></span><span id="force-target"></span><span id="force-text"></span>
            <span id="force-goal"></span><span id="kest"></span><div id="slow-notice" hidden></div>`;
          const { BarStatus } = await import('/static/status.js');
          const status = new BarStatus();
          status.setConfig(config);
          """ + script + "\n}", server.config())
    finally:
        ctx.close()


def test_slow_simulation_notice_and_fixed_scale(browser, server):
    """status.js alone, fed states: a sustained dip below page.slow_rtf is announced, a blip is not,
    and the gauge's scale does not follow the target."""
    result = run_bar_status(browser, server, """
      const state = (rtf, target_force, normal_force) => ({mode: "contact", phase: "estimate", ee: [0.44, 0, 0.02],
        tilt_deg: 0, normal_force, target_force, rtf});
      const wait = (s) => new Promise((r) => setTimeout(r, 1000 * s));
      const notice = () => !document.getElementById('slow-notice').hidden;
      const out = {};
      status.show(state(0.5, 9, 9.8));
      out.blip = notice();
      out.mark_high = parseFloat(document.getElementById('force-target').style.left);
      out.bar = parseFloat(document.getElementById('force-bar').style.width);
      await wait(config.page.slow_notice_s + 0.2);
      status.show(state(0.5, 2, 2.9));
      out.sustained = notice();
      out.text = document.getElementById('slow-notice').textContent;
      out.mark_low = parseFloat(document.getElementById('force-target').style.left);
      status.show(state(0.99, 2, 2.9));
      out.recovered = notice();
      return out;""")
    assert not result["blip"] and result["sustained"] and not result["recovered"], result
    assert "0.50× real time" in result["text"]
    full = server.config()["page"]["force_gauge_max_n"]
    assert result["bar"] == pytest.approx(100 * 9.8 / full, abs=0.01)
    assert result["mark_high"] == result["mark_low"]  # the scale and the mark did not follow the ramp's target


def test_the_bar_says_when_the_tool_is_slowed_on_a_curve(browser, server):
    """status.js alone, fed states: in contact with the curve governor holding the reference back, the bar
    says so and by how much (the tool lags the finger for a reason the operator can read); otherwise not."""
    result = run_bar_status(browser, server, """
      const state = (mode, curve_speed) => ({mode, phase: "regulate", ee: [0.44, 0, 0.02], tilt_deg: 0,
        normal_force: 5, target_force: 5, rtf: 1, curve_speed});
      const words = () => document.querySelector('#mode .words').textContent;
      const ok = () => document.getElementById('mode').classList.contains('pill-ok');
      const why = () => document.getElementById('mode').title;
      const out = {};
      status.show(state("contact", 0.0523));
      out.slowed = [words(), ok(), why()];
      status.show(state("contact", null));
      out.free_to_go = [words(), ok(), why()];
      status.show(state("hold", 0.0523));
      out.hold = words();
      return out;""")
    assert result["slowed"][:2] == ["slowed to 52 mm/s", True] and "curves" in result["slowed"][2], result
    assert result["free_to_go"] == ["in contact", True, ""], result
    assert result["hold"] == "contact lost: re-approaching", result
