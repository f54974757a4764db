// Experimenter page: sessions and their counterbalanced plans, linking the console's last
// trial to a plan step, NASA-TLX links per condition, and timestamped annotations.

const $ = (id) => document.getElementById(id);
let current = null;

async function api(path, body) {
  const init = body === undefined ? {} : {
    method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body),
  };
  const res = await fetch(`/api/study${path}`, init);
  const out = await res.json();
  $("status").textContent = res.ok ? "" : (typeof out.detail === "string" ? out.detail : JSON.stringify(out.detail));
  $("status").className = res.ok ? "" : "bad";
  return res.ok ? out : null;
}

function cell(row, content) {
  const td = row.insertCell();
  if (content instanceof Node) td.append(content); else td.textContent = content;
}

function button(label, onClick) {
  const b = document.createElement("button");
  b.textContent = label;
  b.addEventListener("click", onClick);
  return b;
}

async function refresh() {
  const info = await api("");
  if (!info) return;
  $("sessions").replaceChildren();
  for (const s of info.sessions) {
    const row = $("sessions").insertRow();
    [s.id, s.participant_id, s.design, `${s.done}/${s.steps}`].forEach((v) => cell(row, String(v)));
    cell(row, button("Open", () => show(s.id)));
  }
  if (current !== null) await show(current);
}

async function show(id) {
  const d = await api(`/sessions/${id}`);
  if (!d) return;
  current = id;
  $("detail").hidden = false;
  $("detail-title").textContent = `Session ${id}: participant ${d.session.participant_id}`;
  const rated = new Set(d.tlx.map((t) => t.condition));
  $("plan").replaceChildren();
  d.progress.forEach((st, i) => {
    const row = $("plan").insertRow();
    [st.position + 1, st.condition, st.task].forEach((v) => cell(row, String(v)));
    cell(row, st.trial_id === null ? "—" : `#${st.trial_id} ${st.finished ? "finished" : "not finished"}`);
    const last = i + 1 === d.progress.length || d.progress[i + 1].condition !== st.condition;
    const link = document.createElement("a");
    link.href = `/static/tlx.html?session=${id}&condition=${st.condition}`;
    link.target = "_blank";
    link.textContent = rated.has(st.condition) ? "done" : "form";
    cell(row, last ? link : "");
    cell(row, st.trial_id === null ? button("Record last trial", async () => {
      if (await api(`/sessions/${id}/trials`, { position: st.position })) await refresh();
    }) : "");
  });
  $("notes").replaceChildren(...d.annotations.map((a) => {
    const li = document.createElement("li");
    li.textContent = `${new Date(a.at * 1000).toLocaleTimeString()}: ${a.text}`;
    return li;
  }));
}

$("enrol").addEventListener("submit", async (ev) => {
  ev.preventDefault();
  let demographics = null;
  try {
    demographics = $("demographics").value.trim() ? JSON.parse($("demographics").value) : null;
  } catch (err) {
    $("status").textContent = `demographics: not JSON (${err.message})`;
    $("status").className = "bad";
    return;
  }
  const out = await api("/participants", { participant_id: $("pid").value, demographics });
  if (out) { current = out.session.id; $("pid").value = $("demographics").value = ""; await refresh(); }
});

$("annotate").addEventListener("submit", async (ev) => {
  ev.preventDefault();
  if (current === null) return;
  if (await api(`/sessions/${current}/annotations`, { text: $("note").value })) { $("note").value = ""; await show(current); }
});

refresh();
