// Swabbing tasks on the page: the task panel (task, condition, trial buttons, the one-click
// autonomous run), the live HUD, the result card, and an overlay layer with the dashed yellow
// task and the swept area (a coarse mask sent with each `trial` message, docs/protocol.md).

import { CONDITION, END_STATES } from "./protocol.js";

const YELLOW = "#ffd60a";
const SWEPT = [64, 196, 255, 90]; // RGBA of a swabbed cell
const ENDED = new Set(END_STATES);
const CONTROL_WAIT_MS = 3000;
const MASK_TILE_CELLS = 8; // the swept mask is drawn in tiles this size where the lens bends lines

const $ = (id) => document.getElementById(id);
const fmt = (x, digits, unit) => (x === null || x === undefined ? "—" : `${x.toFixed(digits)}${unit}`);

function mmss(s) {
  const m = Math.floor(s / 60);
  return `${m}:${String(Math.floor(s % 60)).padStart(2, "0")}`;
}

/** Draws the selected (or running) task and the swept area under the tool's ring and trace. */
export class TaskLayer {
  constructor(overlay) {
    this.overlay = overlay;
    this.task = null;
    this.mask = null; // {canvas, header}
    this.showPlan = false;
  }

  setTask(task, showPlan) {
    this.task = task;
    this.showPlan = showPlan;
    this.overlay.invalidate();
  }

  setMask(mask) {
    if (!mask) {
      this.mask = null;
      this.overlay.invalidate();
      return;
    }
    const bytes = Uint8Array.from(atob(mask.bits), (c) => c.charCodeAt(0));
    const canvas = this.mask?.canvas ?? document.createElement("canvas");
    canvas.width = mask.nx;
    canvas.height = mask.ny;
    const ctx = canvas.getContext("2d");
    const img = ctx.createImageData(mask.nx, mask.ny);
    for (let k = 0; k < mask.nx * mask.ny; k++) {
      if (bytes[k >> 3] & (0x80 >> (k & 7))) img.data.set(SWEPT, 4 * k);
    }
    ctx.putImageData(img, 0, 0);
    this.mask = { canvas, header: mask };
    this.overlay.invalidate();
  }

  draw(ov) {
    this.drawMask(ov);
    if (!this.task) return;
    const { ctx } = ov;
    const s = ov.scale || 1;
    const line = (pts, close) => {
      ctx.beginPath();
      ov.camera.projectPolyline(pts, close).forEach((uv, i) => {
        const [x, y] = ov.px(uv);
        if (i) ctx.lineTo(x, y);
        else ctx.moveTo(x, y);
      });
      if (close) ctx.closePath();
    };
    ctx.save();
    ctx.lineJoin = "round";
    ctx.lineCap = "round";
    if (this.task.path) {
      const p0 = this.task.path[0];
      ctx.strokeStyle = "rgba(255,214,10,0.13)"; // the band the swab sweeps: the target
      ctx.lineWidth = ov.metresToPx(this.task.swab_diameter_m, p0);
      line(this.task.path, false);
      ctx.stroke();
    }
    if (this.task.area) {
      ctx.fillStyle = "rgba(255,214,10,0.10)";
      line(this.task.area, true);
      ctx.fill();
    }
    if (this.task.plan && this.showPlan) {
      ctx.strokeStyle = "rgba(255,214,10,0.5)";
      ctx.lineWidth = 1.5 * s;
      ctx.setLineDash([2 * s, 5 * s]);
      line(this.task.plan, false);
      ctx.stroke();
    }
    ctx.strokeStyle = YELLOW;
    ctx.lineWidth = 2.5 * s;
    ctx.setLineDash([12 * s, 8 * s]);
    line(this.task.path ?? this.task.area, !this.task.path);
    ctx.stroke();
    ctx.restore();
  }

  drawMask(ov) {
    if (!this.mask) return;
    const h = this.mask.header;
    const { canvas } = this.mask;
    // One affine piece per tile: the whole mask at once where the lens keeps lines straight.
    const tile = ov.camera.curved ? MASK_TILE_CELLS : Math.max(canvas.width, canvas.height);
    const { ctx } = ov;
    ctx.save();
    ctx.imageSmoothingEnabled = true;
    for (let j0 = 0; j0 < canvas.height; j0 += tile) {
      for (let i0 = 0; i0 < canvas.width; i0 += tile) {
        const tw = Math.min(tile, canvas.width - i0);
        const th = Math.min(tile, canvas.height - j0);
        const at = (i, j) => ov.px(ov.camera.project([h.origin_m[0] + i * h.cell_m, h.origin_m[1] + j * h.cell_m, h.z_m]));
        const p00 = at(i0, j0);
        const p10 = at(i0 + tw, j0);
        const p01 = at(i0, j0 + th);
        ctx.setTransform((p10[0] - p00[0]) / tw, (p10[1] - p00[1]) / tw, (p01[0] - p00[0]) / th,
          (p01[1] - p00[1]) / th, p00[0], p00[1]);
        ctx.drawImage(canvas, i0, j0, tw, th, 0, 0, tw, th);
      }
    }
    ctx.restore();
  }
}

/** The task panel, the live HUD and the result card. */
export class TaskPanel {
  constructor({ layer, session, toast }) {
    this.layer = layer;
    this.session = session;
    this.toast = toast;
    this.tasks = [];
    this.trial = null;
    this.el = {
      task: $("task-select"), condition: $("condition-select"), start: $("trial-start"),
      pause: $("trial-pause"), resume: $("trial-resume"), finish: $("trial-finish"), abort: $("trial-abort"),
      auto: $("run-auto"), status: $("hud-status"), time: $("hud-time"), coverage: $("hud-coverage"),
      excess: $("hud-excess"), rms: $("hud-rms"), force: $("hud-force"), card: $("result-card"),
      cardTitle: $("result-title"), cardBody: $("result-body"), cardClose: $("result-close"),
    };
    const el = this.el;
    el.task.onchange = () => this.showSelected();
    el.condition.onchange = () => this.showSelected();
    el.start.onclick = () => this.start(el.condition.value);
    el.auto.onclick = () => this.start("autonomous");
    el.pause.onclick = () => this.command("pause");
    el.resume.onclick = () => this.command("resume");
    el.finish.onclick = () => this.command("finish");
    el.abort.onclick = () => this.command("abort");
    el.cardClose.onclick = () => { el.card.hidden = true; };
    this.render();
  }

  /** The condition picked in the panel (or that of the running trial). */
  get condition() {
    return this.running ? this.trial.mode : this.el.condition.value;
  }

  get running() {
    return this.trial !== null && !ENDED.has(this.trial.status);
  }

  async load() {
    const [tasks, trial] = await Promise.all([
      fetch("/api/tasks").then((r) => r.json()),
      fetch("/api/trial").then((r) => r.json()),
    ]);
    this.tasks = tasks.tasks;
    const chosen = this.el.task.value;
    this.el.task.replaceChildren(...this.tasks.map((t) => new Option(t.name, t.name)));
    if (chosen) this.el.task.value = chosen;
    this.setTrial(trial.trial);
  }

  taskNamed(name) {
    return this.tasks.find((t) => t.name === name) ?? null;
  }

  showSelected() {
    const name = this.running ? this.trial.task : this.el.task.value;
    this.layer.setTask(this.taskNamed(name), this.condition === "autonomous");
    this.render();
  }

  setTrial(trial) {
    this.trial = trial;
    if (trial) {
      this.layer.setMask(trial.mask);
      if (!ENDED.has(trial.status)) {
        this.el.task.value = trial.task;
        this.el.condition.value = trial.mode;
      }
    }
    this.showSelected();
  }

  /** Replay: the recorded trial in the HUD and the overlay, with the recording's own tasks. */
  showReplay(trial, tasks) {
    const task = trial ? tasks.find((t) => t.name === trial.task) ?? null : null;
    this.layer.setTask(task, trial?.mode === "autonomous");
    this.layer.setMask(trial?.mask ?? null);
    this.renderHud(trial);
  }

  setState(state) {
    const f = state.normal_force;
    this.el.force.textContent = f === undefined ? "—" : `${Math.max(0, f).toFixed(1)} N`; // no "-0.0"
  }

  async ensureControl() {
    if (this.session.isOperator) return true;
    if (!this.session.claimForTouch()) return false;
    const t0 = performance.now();
    while (!this.session.isOperator && performance.now() - t0 < CONTROL_WAIT_MS) {
      await new Promise((r) => setTimeout(r, 50));
    }
    return this.session.isOperator;
  }

  async start(mode) {
    if (!(await this.ensureControl())) {
      this.toast("Take control to run a trial");
      return;
    }
    this.el.card.hidden = true;
    await this.post("/api/trial/start", { task: this.el.task.value, mode });
  }

  async command(name) {
    await this.post(`/api/trial/${name}`);
  }

  async post(path, body) {
    const r = await fetch(path, {
      method: "POST",
      headers: body ? { "Content-Type": "application/json" } : {},
      body: body ? JSON.stringify(body) : undefined,
    });
    const answer = await r.json();
    if (!r.ok) {
      this.toast(answer.message ?? answer.error ?? `refused (${r.status})`);
      return;
    }
    this.setTrial(answer.trial);
  }

  showResult(msg) {
    const r = msg.result;
    const m = r.metrics;
    const el = this.el;
    el.cardTitle.textContent = `${r.task} · ${r.mode} (${r.condition}) — ${r.finished ? "finished" : r.end_reason}`;
    const rows = [
      ["Completion time", mmss(m.completion_s) + ` (${m.completion_s.toFixed(1)} s)`],
      ["Coverage", fmt(m.coverage_pct, 1, " %")],
      ["Excess", fmt(m.excess_pct, 1, " %")],
      ["Path RMS", fmt(m.path_rms_mm, 1, " mm")],
      ["Force RMS error", fmt(m.force_rms_err_n, 2, " N")],
      ["Force range", m.force_min_n === null ? "—" : `${m.force_min_n.toFixed(1)} – ${m.force_max_n.toFixed(1)} N`],
      ["Contact losses", String(m.contact_losses)],
    ];
    const file = document.createElement("dd");
    file.className = "file";
    file.textContent = msg.file ? `saved as ${msg.file}` : "the record could not be saved";
    el.cardBody.replaceChildren(...rows.flatMap(([k, v]) => {
      const dt = document.createElement("dt");
      const dd = document.createElement("dd");
      dt.textContent = k;
      dd.textContent = v;
      return [dt, dd];
    }), file);
    el.card.dataset.finished = String(r.finished);
    el.card.hidden = false;
  }

  render() {
    const { el, trial } = this;
    const running = this.running;
    const auto = running && trial.mode === "autonomous";
    const mine = running && this.session.isOperator; // the operator's trial: the others watch its status
    el.task.disabled = el.condition.disabled = running;
    el.start.hidden = el.auto.hidden = running;
    el.pause.hidden = !(mine && auto && trial.status !== "paused");
    el.resume.hidden = !(mine && auto && trial.status === "paused");
    el.finish.hidden = !mine || auto;
    el.abort.hidden = !mine;
    el.start.textContent = el.condition.value === "autonomous" ? "Start" : `Start ${CONDITION[el.condition.value]}`;
    this.renderHud(trial);
    document.body.dataset.condition = this.condition;
  }

  renderHud(trial) {
    const { el } = this;
    el.status.textContent = trial ? `${trial.task} · ${trial.condition} · ${trial.status}` : "no trial";
    el.status.dataset.status = trial ? trial.status : "idle";
    el.time.textContent = trial ? mmss(trial.time_s) : "—";
    el.coverage.textContent = trial ? fmt(trial.coverage_pct, 1, " %") : "—";
    el.excess.textContent = trial ? fmt(trial.excess_pct, 1, " %") : "—";
    el.rms.textContent = trial ? fmt(trial.path_rms_mm, 1, " mm") : "—";
  }
}
