// viper station: the run screen. Vanilla JS, no build step: the page is served as written.
"use strict";
const COMMANDS = ["Start", "Stop", "Hold", "Unhold", "Suspend", "Unsuspend", "Reset", "Clear", "Abort"];
const $ = (id) => document.getElementById(id);
let me = null, ws = null, last = null, shownSelection = null;

function text(el, s) { el.textContent = s == null ? "" : String(s); }
function fmt(v, digits) { return v == null ? "-" : Number(v).toFixed(digits); }
function clock(t) { return t == null ? "" : new Date(t * 1000).toLocaleTimeString([], {hour12: false}); }

async function api(path, body) {
  const opts = body === undefined ? {} : {method: "POST", headers: {"Content-Type": "application/json"},
                                          body: JSON.stringify(body)};
  const r = await fetch(path, {credentials: "same-origin", ...opts});
  let data = null;
  try { data = await r.json(); } catch (e) { data = null; }
  if (r.status === 401 && path !== "/api/login") showLogin();
  return {ok: r.ok, status: r.status, data};
}

function showLogin() {
  me = null;
  if (ws) { ws.onclose = null; ws.close(); ws = null; }
  $("run-view").hidden = true; $("login-view").hidden = false; $("logout").hidden = true;
  text($("who"), ""); $("link").className = "link"; text($("link"), "offline");
}

async function showRun(user) {
  me = user;
  $("login-view").hidden = true; $("run-view").hidden = false; $("logout").hidden = false;
  text($("who"), `${user.name} (${user.role})`);
  $("engineer").hidden = user.role !== "engineer";
  await loadChoices();
  connect();
}

async function loadChoices() {
  const c = await api("/api/choices");
  if (c.ok) {
    fill($("recipe"), c.data.recipes); fill($("plan"), c.data.plans);
    shownSelection = null;
  }
}

function fill(sel, names) {
  sel.innerHTML = "";
  for (const n of names) { const o = document.createElement("option"); o.value = o.textContent = n; sel.appendChild(o); }
}

function connect() {
  const proto = location.protocol === "https:" ? "wss:" : "ws:";
  ws = new WebSocket(`${proto}//${location.host}/ws`);
  ws.onopen = () => { $("link").className = "link up"; text($("link"), "live"); };
  ws.onmessage = (ev) => render(JSON.parse(ev.data));
  ws.onclose = (ev) => {
    $("link").className = "link"; text($("link"), "reconnecting");
    ws = null;
    if (ev.code === 4401) { showLogin(); return; }
    if (me) setTimeout(connect, 1000);
  };
}

function buttons() {
  const box = $("buttons");
  for (const c of COMMANDS) {
    const b = document.createElement("button");
    b.id = "cmd-" + c; b.className = "cmd-" + c; b.textContent = c; b.disabled = true;
    b.addEventListener("click", () => send(c));
    box.appendChild(b);
  }
}

async function send(c) {
  if (c === "Abort" && !confirm("Abort: stop the cell at once? The part in progress is rejected.")) return;
  const body = {command: c};
  if (c === "Start") body.parts = parseInt($("order-parts").value, 10);
  const r = await api("/api/command", body);
  text($("notice"), r.ok ? "" : (r.data && r.data.message) || `refused (${r.status})`);
}

function render(s) {
  last = s;
  text($("cell"), `${s.cell} cell`);
  $("banner").className = "banner state-" + s.state;
  text($("state"), s.state);
  const extra = [];
  if (s.busy) extra.push(`${s.busy} in progress`);
  if (s.requested && s.requested.length) extra.push(`requested: ${s.requested.join(", ")}`);
  text($("reason"), [s.reason, ...extra].filter(Boolean).join(" | "));
  for (const c of COMMANDS) $("cmd-" + c).disabled = !s.allowed.includes(c);
  const eng = me && me.role === "engineer";
  $("select").disabled = !eng || !s.can_select;
  $("select").title = eng ? "" : "an engineer selects the recipe and plan";
  const sel = s.selection;
  const key = sel ? `${sel.recipe}|${sel.plan}` : null;
  if (sel && key !== shownSelection) {                 // the lists show what is loaded
    $("recipe").value = sel.recipe; $("plan").value = sel.plan;
  }
  shownSelection = key;
  text($("selection"), sel ? `${sel.recipe} (${sel.recipe_name}) with ${sel.plan}: ${sel.settings} settings, `
       + `${sel.certified ? "certified" : "not certified"}`
       + (sel.warnings && sel.warnings.length ? ` (${sel.warnings.join("; ")})` : "") : "nothing selected");
  $("selection").classList.toggle("warn", !!(sel && sel.warnings && sel.warnings.length));
  images(s.images || []); bar(s.current);
  counters(s); progress(s.current, "progress", "cur-part"); progress(s.finished, "last-progress", "last-part"); alarms(s.alarms, s.unacked_alarms); parts(s.parts || []);
}

function counters(s) {
  const c = s.counters;
  text($("c-parts"), c.parts); text($("c-passes"), c.passes); text($("c-rejects"), c.rejects);
  text($("c-yield"), c.yield == null ? "-" : (100 * c.yield).toFixed(1) + " %");
  text($("c-cycle"), c.cycle_time_s == null ? "-" : `${fmt(c.cycle_time_s, 2)} s (mean ${fmt(c.mean_cycle_time_s, 2)})`);
  text($("c-order"), s.order.parts ? `${s.order.done} / ${s.order.parts}` : "-");
  const pred = s.selection && s.selection.predicted, t = c.truth;
  const pct = (v) => v == null ? "-" : (100 * v).toFixed(2) + " %";
  text($("fr-plan"), pred ? `${pct(pred.false_reject_rate)} of good parts` : "-");
  text($("fa-plan"), pred ? `${pct(pred.false_accept_rate)} of parts` : "-");
  text($("fr-seen"), t ? `${t.false_rejects} of ${t.good} good parts (simulated truth)` : "- (needs the truth: sim cell)");
  text($("fa-seen"), t ? `${t.false_accepts} of ${t.decided} parts` : "-");
}

function progress(cur, boxId, titleId) {
  const box = $(boxId), title = $(titleId);
  box.innerHTML = "";
  text(title, !cur ? "none" : `part ${cur.part_id} (inspection ${cur.inspection_id})`
       + (cur.ended ? `: ${cur.verdict} ${cur.code_name || ""}${cur.reason ? " - " + cur.reason : ""}` : ": in progress"));
  title.className = cur && cur.ended ? "v-" + cur.verdict : "muted";
  if (!cur) return;
  for (const st of cur.settings) {
    const row = document.createElement("div");
    row.className = "setting";
    row.innerHTML = `<span class="name">setting ${st.index}</span><span class="status"></span><span class="ents"></span>`;
    text(row.querySelector(".status"), st.status + (st.attempts > 1 ? ` x${st.attempts}` : ""));
    for (const e of st.entities) {
      const chip = document.createElement("span");
      chip.className = "chip" + (e.decision ? " d-" + e.decision : "");
      chip.textContent = e.decision ? `${e.name} ${fmt(e.length_mm, 3)} mm P=${fmt(e.p_conform, 3)} ${e.decision}`
                                    : `${e.name} ...`;
      if (e.reason) chip.title = e.reason;
      row.querySelector(".ents").appendChild(chip);
    }
    box.appendChild(row);
  }
}

function bar(cur) {                       // the part in progress: entities looked at, settings acquired
  const box = $("cur-bar");
  box.hidden = !cur;
  if (!cur) return;
  let ents = 0, seen = 0, acq = 0;
  for (const st of cur.settings) {
    ents += st.entities.length; seen += st.entities.filter((e) => e.decision).length;
    if (st.status !== "pending") acq += 1;
  }
  $("cur-fill").style.width = (ents ? 100 * seen / ents : 0) + "%";
  const t = cur.started_at && last ? ` | ${fmt(last.time - cur.started_at, 1)} s` : "";
  text($("cur-bar-text"), `settings acquired ${acq} / ${cur.settings.length} | entities measured ${seen} / ${ents}${t}`);
}

function figure(src, caption, title) {
  const f = document.createElement("figure");
  f.innerHTML = "<img alt=''><figcaption></figcaption>";
  if (src) f.querySelector("img").src = src;
  text(f.querySelector("figcaption"), caption);
  f.addEventListener("click", () => zoom(f.querySelector("img").src, title || caption));
  return f;
}

const shown = {};                          // setting -> version drawn
function images(list) {
  const box = $("images");
  if (!list.length) {
    if (Object.keys(shown).length) { box.innerHTML = "<p class='muted'>no image yet</p>"; }
    for (const k of Object.keys(shown)) delete shown[k];
    return;
  }
  if (box.querySelector("p")) box.innerHTML = "";
  for (const im of list) {
    const caption = `setting ${im.setting}: part ${im.part_id}, look ${im.attempt + 1}, ${im.looks} edges`;
    let f = box.querySelector(`figure[data-setting="${im.setting}"]`);
    if (!f) {
      f = figure("", caption, `setting ${im.setting}`); f.dataset.setting = im.setting; box.appendChild(f);
    }
    text(f.querySelector("figcaption"), caption);
    if (shown[im.setting] !== im.version) {
      shown[im.setting] = im.version;
      f.querySelector("img").src = `/api/images/live/${im.setting}.jpg?v=${im.version}`;
      f.dataset.version = im.version;
    }
  }
}

let scale = 0;                             // 0: fit the window
function zoom(src, title) {
  const img = $("zoom-img");
  img.src = src; text($("zoom-title"), title); scale = 0; zoomTo(0);
  if (!$("zoom").open) $("zoom").showModal();
}
function zoomTo(s) {
  const img = $("zoom-img");
  scale = s;
  img.className = s ? "" : "fit";
  img.style.width = s ? `${Math.round(img.naturalWidth * s)}px` : "";
  text($("zoom-level"), s ? `${Math.round(100 * s)} %` : "fit");
}
function zoomStep(k) {
  const img = $("zoom-img"), view = $("zoom-view");
  const now = scale || (img.clientWidth / (img.naturalWidth || 1));
  zoomTo(Math.min(4, Math.max(0.1, now * k)));
  view.scrollLeft = (view.scrollWidth - view.clientWidth) / 2; view.scrollTop = (view.scrollHeight - view.clientHeight) / 2;
}

function alarms(list, unacked) {
  text($("alarm-count"), unacked ? unacked : "");
  const body = $("alarms").querySelector("tbody");
  body.innerHTML = "";
  for (const a of list) {
    const tr = document.createElement("tr");
    tr.className = a.acked_by ? "" : "unacked";
    for (const v of [clock(a.time), a.device, a.code, a.text]) {
      const td = document.createElement("td"); text(td, v); tr.appendChild(td);
    }
    const td = document.createElement("td");
    if (a.acked_by) text(td, `${a.acked_by} ${clock(a.acked_at)}`);
    else {
      const b = document.createElement("button");
      b.textContent = "Acknowledge"; b.className = "ack"; b.dataset.alarm = a.id;
      b.addEventListener("click", () => api(`/api/alarms/${a.id}/ack`, {}));
      td.appendChild(b);
    }
    tr.appendChild(td); body.appendChild(tr);
  }
}

function parts(list) {
  const body = $("parts").querySelector("tbody");
  body.innerHTML = "";
  for (const p of list) {
    const tr = document.createElement("tr");
    tr.dataset.row = p.id;
    if (String(p.id) === picked) tr.className = "picked";
    tr.addEventListener("click", () => detail(p.id));
    const cells = [p.id, p.part_id, p.verdict || p.state, p.result_name, p.reason, clock(p.ended_at)];
    cells.forEach((v, i) => {
      const td = document.createElement("td"); text(td, v);
      if (i === 2) td.className = "v-" + (p.verdict || "");
      tr.appendChild(td);
    });
    body.appendChild(tr);
  }
}

let picked = null;
async function detail(row) {
  const r = await api(`/api/parts/${row}/measurements`);
  if (!r.ok) { text($("notice"), (r.data && r.data.detail) || `part row ${row}: ${r.status}`); return; }
  picked = String(row);
  text($("detail-row"), row);
  const body = $("looks").querySelector("tbody");
  body.innerHTML = "";
  for (const m of r.data) {
    const tr = document.createElement("tr");
    const cells = [m.entity, m.setting_index, m.attempt + 1, fmt(m.length_mm, 4),
                   `${fmt(m.nominal_mm, 3)} / ${fmt(m.tolerance_mm, 3)}`, fmt(m.p_conform, 4), m.decision,
                   m.final ? m.final_decision : "", m.reason || ""];
    cells.forEach((v, i) => {
      const td = document.createElement("td"); text(td, v);
      if (i === 6) td.className = "d-" + m.decision;
      tr.appendChild(td);
    });
    body.appendChild(tr);
  }
  $("detail").hidden = false;
  if (last) parts(last.parts || []);
  const shots = await api(`/api/parts/${row}/images`), box = $("detail-images");
  box.innerHTML = "";
  const list = shots.ok ? shots.data : [];
  text($("detail-images-note"), list.length ? "(click to zoom)" : "none kept (the --images policy keeps failures by default)");
  for (const im of list) {
    box.appendChild(figure(`/api/parts/${row}/images/${im.setting}/${im.attempt}.jpg`,
                           `setting ${im.setting}, look ${im.attempt + 1}: ${im.entities.join(", ")}`,
                           `part row ${row}, setting ${im.setting}, look ${im.attempt + 1}`));
  }
}

async function select() {
  const r = await api("/api/select", {recipe: $("recipe").value, plan: $("plan").value});
  const box = $("select-error");
  if (r.ok) { box.hidden = true; text($("notice"), ""); return; }
  const d = r.data || {};
  box.hidden = false;
  text($("err-file"), d.file || ""); text($("err-field"), d.field || ""); text($("err-reason"), d.reason || d.message || "");
}

function rows(tbody, list) {
  tbody.innerHTML = "";
  for (const cells of list) {
    const tr = document.createElement("tr");
    for (const v of cells) { const td = document.createElement("td"); text(td, v); tr.appendChild(td); }
    tbody.appendChild(tr);
  }
}

async function preview() {
  const name = $("plan").value, r = await api(`/api/plans/${encodeURIComponent(name)}/preview`);
  $("preview").hidden = false;
  const body = $("preview-table").querySelector("tbody");
  if (!r.ok) {
    const d = r.data || {};
    text($("preview-summary"), `${name}: ${d.message || (d.detail && d.detail.message) || r.status}`);
    rows(body, []); return;
  }
  const p = r.data, pct = (v) => v == null ? "-" : (100 * v).toFixed(3) + " %";
  text($("preview-summary"), `${p.plan}: ${p.settings} settings, ${p.certified ? "certified" : "not certified"}, `
       + `U95 <= ${p.capability_k} x tolerance at P >= ${p.threshold}; per part: false rejects `
       + `${pct(p.part.false_reject_rate)} of good parts, false accepts ${pct(p.part.false_accept_rate)} `
       + `(digest ${String(p.plan_digest).slice(0, 19)})`);
  rows(body, p.entities.map((e) => [e.name, e.setting, `${fmt(e.nominal_mm, 3)} / ${fmt(e.tolerance_mm, 3)}`,
       fmt(e.probability, 4), fmt(e.u95_mm, 4), fmt(e.tur, 2), fmt(e.predicted_cg, 2), pct(e.false_reject_rate),
       pct(e.false_accept_rate)]));
}

async function capability() {
  const r = await api("/api/capability"), body = $("capability-table").querySelector("tbody");
  $("capability").hidden = false;
  if (!r.ok) { text($("capability-summary"), (r.data && r.data.message) || `refused (${r.status})`); rows(body, []); return; }
  const c = r.data;
  text($("capability-summary"), `this station's run ${c.run_id}: ${c.parts} parts, yield `
       + (c.yield == null ? "-" : (100 * c.yield).toFixed(1) + " %") + " (the first look of each part, as viper report)");
  rows(body, c.entities.map((e) => {
    const p = e.production;
    const g = e.type1.map((t) => `${fmt(t.cg, 2)} / ${fmt(t.cgk, 2)} (${t.part_id}, ${t.n})`).join("; ") || "-";
    const warn = [p.warning, ...e.type1.map((t) => t.warning)].filter(Boolean).join("; ");
    return [e.name, e.n, fmt(e.mean_mm, 4), fmt(e.sd_mm, 4), `${fmt(p.cp, 2)} / ${fmt(p.cpk, 2)} (${p.n})`, g,
            fmt(e.observed_vs_planned, 2), e.drift_flag ? "DRIFT" : "no", warn];
  }));
}

async function upload() {
  const f = $("upload-file").files[0];
  const result = $("upload-result"), table = $("upload-errors");
  if (!f) { text(result, "choose a recipe file first"); return; }
  const name = $("upload-name").value || f.name;
  const r = await api("/api/recipes", {name, text: await f.text()});
  if (r.ok) {
    table.hidden = true; result.className = "v-pass";
    text(result, `${r.data.recipe} saved (recipe ${r.data.name}: ${r.data.entities.length} entities); `
         + "plan it, then choose it above");
    await loadChoices();
    return;
  }
  const d = r.data || {};
  result.className = "error"; text(result, d.message || (d.detail && d.detail.message) || `refused (${r.status})`);
  table.hidden = !(d.problems && d.problems.length);
  rows(table.querySelector("tbody"), (d.problems || []).map((p) => [p.file, p.field, p.reason]));
}

$("preview-btn").addEventListener("click", preview);
$("capability-btn").addEventListener("click", capability);
$("upload-btn").addEventListener("click", upload);
$("upload-file").addEventListener("change", () => {
  const f = $("upload-file").files[0]; if (f) $("upload-name").value = f.name;
});
$("login-form").addEventListener("submit", async (ev) => {
  ev.preventDefault();
  const r = await api("/api/login", {user: $("login-user").value, password: $("login-password").value});
  $("login-password").value = "";
  if (r.ok) { text($("login-error"), ""); showRun(r.data); }
  else text($("login-error"), (r.data && r.data.detail) || "login failed");
});
$("logout").addEventListener("click", async () => { await api("/api/logout", {}); showLogin(); });
$("select").addEventListener("click", select);
$("detail-close").addEventListener("click", () => { $("detail").hidden = true; picked = null; });
$("zoom-close").addEventListener("click", () => $("zoom").close());
$("zoom-in").addEventListener("click", () => zoomStep(1.5));
$("zoom-out").addEventListener("click", () => zoomStep(1 / 1.5));
$("zoom-fit").addEventListener("click", () => zoomTo(0));
$("zoom-view").addEventListener("wheel", (ev) => { ev.preventDefault(); zoomStep(ev.deltaY < 0 ? 1.25 : 0.8); },
                                {passive: false});
buttons();
api("/api/me").then((r) => { if (r.ok) showRun(r.data); else showLogin(); });
