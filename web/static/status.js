// The bar's live status: what the robot is doing in words (with the first contact's progress, and
// why the tool lags the finger when the curve governor slows it),
// the force on a fixed scale with the target marked, the stiffness estimate, and a notice when
// the simulation runs slower than the clock. Always the live robot: a replay never draws here.

const $ = (id) => document.getElementById(id);

/** The phase in words: the controller's mode and phase as an operator reads them. */
function phaseWords(state, estop) {
  if (estop || state.mode === "estop") return "e-stop";
  if (state.mode === "approach") return "finding the surface";
  if (state.mode === "hold") return "contact lost: re-approaching";
  if (state.mode === "contact") {
    return { align: "aligning", estimate: "measuring stiffness" }[state.phase] ?? "in contact";
  }
  return "off the surface";
}

export class BarStatus {
  constructor() {
    this.el = {
      mode: $("mode"), words: $("mode").querySelector(".words"), pct: $("mode").querySelector(".pct"),
      bar: $("force-bar"), target: $("force-target"), text: $("force-text"), goal: $("force-goal"),
      kest: $("kest"), slow: $("slow-notice"),
    };
    this.cfg = null;
    this.phase = "";
    this.progress = 0;
    this.tiltStart = 0;
    this.slowSince = null;
  }

  setConfig(config) {
    this.cfg = config;
  }

  /** First-contact progress in [0, 1] (monotone within a phase), or null when there is none. */
  phaseProgress(words, state) {
    const c = this.cfg.contact;
    if (words !== this.phase) {
      this.phase = words;
      this.progress = 0;
      this.tiltStart = state.tilt_deg ?? 0;
    }
    let p = null;
    if (words === "finding the surface") {
      const hoverZ = this.cfg.surface.height_m + c.hover_height_m;
      p = (hoverZ - state.ee[2]) / c.hover_height_m;
    } else if (words === "aligning") {
      this.tiltStart = Math.max(this.tiltStart, state.tilt_deg ?? 0);
      const span = this.tiltStart - c.aligned_deg;
      p = span > 0 ? (this.tiltStart - state.tilt_deg) / span : 1;
    } else if (words === "measuring stiffness") {
      p = (state.target_force - c.ramp_start_n) / (c.ramp_end_n - c.ramp_start_n);
    }
    if (p === null) return null;
    this.progress = Math.max(this.progress, Math.min(0.99, Math.max(0, p)));
    return this.progress;
  }

  show(state, estop) {
    if (!this.cfg) return;
    const { el } = this;
    const words = phaseWords(state, estop);
    const progress = this.phaseProgress(words, state);
    const slowed = words === "in contact" && state.curve_speed != null;
    el.words.textContent = slowed ? `slowed to ${Math.round(1000 * state.curve_speed)} mm/s` : words;
    el.mode.title = slowed ? "in contact, held to this speed: the surface curves faster than the swab can turn "
      + "onto it (or, just after a touch, its curvature is not known yet)" : "";
    el.pct.textContent = progress === null ? "" : ` ${Math.round(100 * progress)} %`;
    el.mode.dataset.phase = words;
    el.mode.dataset.progress = progress === null ? "" : String(progress);  // unrounded: the words round it
    el.mode.style.setProperty("--progress", `${100 * (progress ?? 0)}%`);
    el.mode.classList.toggle("pill-bad", words === "e-stop");
    el.mode.classList.toggle("pill-ok", words === "in contact");
    el.mode.classList.toggle("pill-progress", progress !== null);

    const full = this.cfg.page.force_gauge_max_n;
    const f = state.normal_force ?? 0;
    const goal = this.cfg.contact.target_force_n; // F*: the ramp's passing targets are not the target
    el.bar.style.width = `${Math.min(100, (100 * Math.max(0, f)) / full)}%`;
    el.target.style.left = `${Math.min(100, (100 * goal) / full)}%`;
    el.text.textContent = Math.max(0, f).toFixed(1);
    el.goal.textContent = ` / ${goal.toFixed(1)}`;
    el.kest.textContent = state.k_est ? `k̂ ${(state.k_est / 1000).toFixed(2)} kN/m` : "";
    this.showSpeed(state.rtf);
  }

  /** The notice that the simulation runs below real time (after a sustained dip, not a blip). */
  showSpeed(rtf) {
    const page = this.cfg.page;
    const now = performance.now() / 1000;
    if (typeof rtf !== "number" || rtf >= page.slow_rtf) {
      this.slowSince = null;
    } else if (this.slowSince === null) {
      this.slowSince = now;
    }
    const slow = this.slowSince !== null && now - this.slowSince >= page.slow_notice_s;
    this.el.slow.hidden = !slow;
    if (slow) {
      this.el.slow.textContent = `Simulation at ${rtf.toFixed(2)}× real time: the robot moves slower than the clock`;
    }
  }
}
