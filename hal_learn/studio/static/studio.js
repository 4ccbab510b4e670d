// The advice studio's page: plain JS over a canvas, no build step. The server holds all state
// and validates everything; this file draws what /api/<domain> answers and turns gestures into
// requests. window.studio exposes the last state of each domain (the browser tests read it).
"use strict";

const LEG_COLORS = ["#e53935", "#fb8c00", "#1e88e5", "#26c6da"];
const LEG_NAMES = ["FL", "FR", "HL", "HR"];
const PICK_PX = 9; // how near (px) a click must be to a footstep or a candidate to pick it

const studio = {
  inflight: 0,
  terrain: { state: null, img: null, imgBoard: null, sel: null, stroke: null, walk: null },
  gridworld: { state: null, img: null, imgKey: null, sel: null, rooms: null },
};
window.studio = studio;

const $ = (id) => document.getElementById(id);
const esc = (s) => String(s).replace(/[&<>"]/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;" }[c]));

// --- requests, busy state, messages -------------------------------------------------------------
function setBusy(on, label) {
  studio.inflight += on ? 1 : -1;
  const busy = studio.inflight > 0;
  document.body.classList.toggle("busy", busy);
  $("busy").hidden = !busy;
  if (on && label) $("busy-text").textContent = label + "…";
  document.querySelectorAll(".toolbar button, .toolbar select, .toolbar input").forEach((el) => (el.disabled = busy));
}

function showError(msg) {
  const el = $("error");
  el.textContent = msg;
  el.hidden = false;
}

function clearError() {
  $("error").hidden = true;
  $("error").textContent = "";
}

async function api(path, body, label) {
  setBusy(true, label || "Working");
  try {
    const init = body === undefined ? {} : { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body) };
    const res = await fetch(path, init);
    let doc;
    try {
      doc = await res.json();
    } catch (e) {
      doc = { error: `the server answered HTTP ${res.status} without a JSON body` };
    }
    if (!res.ok) {
      showError(doc.error || `HTTP ${res.status}`);
      return null;
    }
    clearError();
    if (doc.message) $("message").textContent = doc.message + (doc.seconds != null ? ` (${doc.seconds.toFixed(2)} s)` : "");
    return doc;
  } catch (e) {
    showError("the studio server did not answer: " + e);
    return null;
  } finally {
    setBusy(false);
  }
}

function loadImage(url) {
  return new Promise((resolve, reject) => {
    const img = new Image();
    img.onload = () => resolve(img);
    img.onerror = () => reject(new Error("could not load " + url));
    img.src = url;
  });
}

function canvasPoint(canvas, ev) {
  const r = canvas.getBoundingClientRect();
  return [((ev.clientX - r.left) * canvas.width) / r.width, ((ev.clientY - r.top) * canvas.height) / r.height];
}

// --- terrain ----------------------------------------------------------------------------------
// A view maps board metres to canvas pixels: u = x, v = width/2 - y (so +y is up), px = (u - u0) * k.
function terrainView(canvas, st) {
  return { u0: 0, v0: 0, k: canvas.width / st.board.length, W: st.board.width };
}
function loupeView(canvas, st, cx, cy) {
  const half = 0.08;
  return { u0: cx - half, v0: st.board.width / 2 - cy - half, k: canvas.width / (2 * half), W: st.board.width };
}
const toPx = (v, x, y) => [(x - v.u0) * v.k, (v.W / 2 - y - v.v0) * v.k];
const toM = (v, px, py) => [px / v.k + v.u0, v.W / 2 - (py / v.k + v.v0)];

function drawTerrain(canvas, view, opts) {
  const T = studio.terrain, st = T.state, ctx = canvas.getContext("2d");
  const b = st.board, res = b.resolution, k = view.k;
  ctx.setTransform(1, 0, 0, 1, 0, 0);
  ctx.fillStyle = "#333";
  ctx.fillRect(0, 0, canvas.width, canvas.height);
  if (T.img) {
    ctx.imageSmoothingEnabled = false;
    ctx.drawImage(T.img, (-res / 2 - view.u0) * k, (-res / 2 - view.v0) * k, T.img.width * res * k, T.img.height * res * k);
  }
  const line = (pts, color, width, dash) => {
    if (!pts || pts.length < 2) return;
    ctx.beginPath();
    ctx.setLineDash(dash || []);
    pts.forEach(([x, y], i) => {
      const [px, py] = toPx(view, x, y);
      i ? ctx.lineTo(px, py) : ctx.moveTo(px, py);
    });
    ctx.strokeStyle = color;
    ctx.lineWidth = width;
    ctx.stroke();
    ctx.setLineDash([]);
  };
  const dot = (x, y, r, fill, stroke) => {
    const [px, py] = toPx(view, x, y);
    ctx.beginPath();
    ctx.arc(px, py, r, 0, 2 * Math.PI);
    if (fill) { ctx.fillStyle = fill; ctx.fill(); }
    if (stroke) { ctx.strokeStyle = stroke; ctx.lineWidth = 2; ctx.stroke(); }
  };
  for (const x of [b.start_x, b.goal_x]) line([[x, -b.width / 2], [x, b.width / 2]], "rgba(255,255,255,0.8)", 1, [6, 4]);
  if (opts.feasible) {
    const g = st.body_grid, s = g.spacing * k;
    ctx.fillStyle = "rgba(255,40,40,0.22)";
    for (let ix = 0; ix < g.nx; ix++)
      for (let iy = 0; iy < g.ny; iy++)
        if (g.feasible[ix * g.ny + iy] === "0") {
          const [px, py] = toPx(view, ix * g.spacing, g.y0 + iy * g.spacing);
          ctx.fillRect(px - s / 2, py - s / 2, s, s);
        }
  }
  const scale = opts.loupe ? 2.2 : 1;
  line(st.plan.body_path, "#ffd600", 2 * scale);
  const adv = st.advice.body_path;
  if (adv && adv.xy) line(adv.xy, "#e040fb", 4 * scale);
  for (const f of st.plan.footsteps) {
    if (f.stuck) {
      const [px, py] = toPx(view, f.x, f.y);
      ctx.strokeStyle = "#fff";
      ctx.lineWidth = 1.5;
      ctx.beginPath(); ctx.moveTo(px - 3, py - 3); ctx.lineTo(px + 3, py + 3); ctx.moveTo(px + 3, py - 3); ctx.lineTo(px - 3, py + 3); ctx.stroke();
    } else dot(f.x, f.y, 3 * scale, LEG_COLORS[f.leg]);
  }
  for (const m of st.advice.corrections) {
    if (!m.chosen || m.board !== b.name) continue;
    line([m.planned, m.chosen], "#00e676", 2 * scale);
    dot(m.chosen[0], m.chosen[1], 3.5 * scale, "#00e676", "#004d40");
  }
  const sel = T.sel;
  if (sel) {
    for (const [x, y] of sel.stance) {
      const [px, py] = toPx(view, x, y);
      ctx.fillStyle = "#fff";
      ctx.fillRect(px - 3 * scale, py - 3 * scale, 6 * scale, 6 * scale);
    }
    for (const c of sel.candidates) dot(c.x, c.y, (c.feasible ? 2.6 : 1.6) * scale, c.feasible ? "#43a047" : "#888");
    const p = sel.candidates[sel.planned];
    if (p) dot(p.x, p.y, 4.5 * scale, null, "#ff9800");
    const f = st.plan.footsteps[sel.step];
    dot(f.x, f.y, 6 * scale, null, "#fff");
  }
  if (T.stroke) line(T.stroke, "#fff", 2);
}

function redrawTerrain() {
  const T = studio.terrain;
  if (!T.state) return;
  const canvas = $("t-canvas");
  drawTerrain(canvas, terrainView(canvas, T.state), { feasible: $("t-feasible").checked });
  const loupe = $("t-loupe");
  if (T.sel) {
    const f = T.state.plan.footsteps[T.sel.step];
    const cs = T.sel.candidates, cx = cs.reduce((a, c) => a + c.x, 0) / cs.length, cy = cs.reduce((a, c) => a + c.y, 0) / cs.length;
    T.loupe = loupeView(loupe, T.state, cx, cy);
    drawTerrain(loupe, T.loupe, { loupe: true });
    const ctx = loupe.getContext("2d");
    ctx.fillStyle = "#fff";
    ctx.font = "12px system-ui";
    ctx.fillText(`step ${T.sel.step}: ${LEG_NAMES[f.leg]} foot`, 6, 16);
  } else {
    T.loupe = null;
    const ctx = loupe.getContext("2d");
    ctx.fillStyle = "#333";
    ctx.fillRect(0, 0, loupe.width, loupe.height);
    ctx.fillStyle = "#ccc";
    ctx.font = "12px system-ui";
    ctx.fillText("Correct a footstep: click one of the plan's", 10, 130);
    ctx.fillText("footsteps to see its candidates here.", 10, 148);
  }
}

function renderTerrainPanels() {
  const st = studio.terrain.state, p = st.plan, a = st.advice, fl = st.files;
  $("t-plan").innerHTML =
    `<div id="t-plan-summary">${esc(p.weights)}: <b>${p.n_steps}</b> footsteps (${p.n_stuck} stuck), body path of ${p.body_path.length} cells; ` +
    `plan ${st.plan_id}, planned in ${p.plan_seconds.toFixed(2)} s</div>`;
  const bp = a.body_path
    ? `${a.body_path.n_actions} moves (${a.body_path.low_level_steps} footsteps)${a.body_path.xy ? "" : " — drawn on another board"}`
    : "none yet: draw one from the start to past the goal line";
  const corr = a.corrections.map((m) => (m.loaded ? "from file" : `${m.board} step ${m.step} (${LEG_NAMES[m.leg]})`));
  $("t-advice").innerHTML =
    `<div>Body path: <span id="t-body-summary">${esc(bp)}</span></div>` +
    `<div>Corrections: <b id="t-n-corrections">${a.n_corrections}</b>${corr.length ? " — " + esc(corr.slice(-6).join(", ")) + (corr.length > 6 ? ", …" : "") : ""}</div>` +
    `<div>Files: <code>${esc(fl.body_demo)}</code> ${fl.body_demo_saved ? "✓" : "–"}, <code>${esc(fl.corrections)}</code> ${fl.corrections_saved ? "✓" : "–"}</div>` +
    `<div>Use them: <code>${esc(fl.command)}</code></div>`;
  const f = st.fit;
  if (f)
    $("t-fit").innerHTML =
      `<table class="kv"><tr><td>mode</td><td>${f.mode}</td></tr><tr><td>QP iterations</td><td>${f.iterations} (converged: ${f.converged})</td></tr>` +
      `<tr><td>|w|</td><td>${f.w_norm}</td></tr><tr><td>slack low / high</td><td>${f.low_slack ?? "-"} / ${f.high_slack ?? "-"}</td></tr>` +
      `<tr><td>fit, replan</td><td>${f.fit_seconds.toFixed(2)} s, ${f.plan_seconds.toFixed(2)} s</td></tr>` +
      `<tr><td>plan change</td><td>${f.footsteps_changed} footsteps moved; body path ${f.body_path_changed ? "changed" : "unchanged"}</td></tr></table>`;
  $("t-undo").title = st.undo ? "undo the " + st.undo : "nothing to undo";
  const w = st.walk;
  if (!w) {
    $("t-walk-result").textContent = "Press Walk to run the plan in simulation.";
    if (!f) $("t-fit").textContent = "Not learned yet: the plan uses the default weights.";
    $("t-strip").hidden = true;
  }
  const mode = document.querySelector('input[name="t-mode"]:checked').value;
  $("t-hint").textContent =
    mode === "draw"
      ? "Draw the body's path with the mouse, from the start (left) to past the goal line (right dashed line). It snaps to the body-path grid; redrawing replaces it."
      : studio.terrain.sel
        ? "Click a better foothold among the green (feasible) candidates, here or in the close-up. Click another footstep to switch."
        : "Click a footstep of the plan where the robot steps badly.";
}

function setTerrainState(state) {
  const T = studio.terrain;
  if (T.state && state.plan_id !== T.state.plan_id) T.sel = null;
  T.state = state;
  renderTerrainPanels();
  const need = state.board.name;
  if (T.imgBoard !== need) {
    T.imgBoard = need;
    const m = /^procedural-(\d+)/.exec(need), sel = $("t-board");
    sel.value = m ? "procedural" : need;
    if (m) $("t-seed").value = m[1];
    $("t-seed-label").hidden = !m;
    const canvas = $("t-canvas");
    canvas.height = Math.round((canvas.width * state.board.width) / state.board.length);
    loadImage(`/api/terrain/heightmap.png?board=${encodeURIComponent(need)}`).then((img) => {
      T.img = img;
      redrawTerrain();
    });
  }
  redrawTerrain();
}

async function terrainPost(path, body, label) {
  const doc = await api(path, body, label);
  if (doc) setTerrainState(doc.state);
  return doc;
}

function nearest(list, view, px, py, maxPx) {
  let best = null, bd = Infinity;
  for (const it of list) {
    const [qx, qy] = toPx(view, it.x, it.y);
    const d = Math.hypot(qx - px, qy - py);
    if (d < bd) { bd = d; best = it; }
  }
  return bd <= maxPx ? best : null;
}

async function terrainClick(view, px, py) {
  const T = studio.terrain, st = T.state;
  const [x, y] = toM(view, px, py);
  if (T.sel) {
    const c = nearest(T.sel.candidates, view, px, py, PICK_PX);
    const cs = T.sel.candidates, xs = cs.map((q) => q.x), ys = cs.map((q) => q.y);
    const inGrid = x >= Math.min(...xs) - 0.01 && x <= Math.max(...xs) + 0.01 && y >= Math.min(...ys) - 0.01 && y <= Math.max(...ys) + 0.01;
    if (c || (inGrid && view === T.loupe) || (inGrid && !nearest(st.plan.footsteps, view, px, py, PICK_PX))) {
      // The server decides: a candidate, feasible, not the planned one (400 otherwise).
      const foothold = c ? [c.x, c.y] : [x, y];
      const doc = await terrainPost("/api/terrain/correction", { plan_id: st.plan_id, step: T.sel.step, foothold }, "Saving the correction");
      if (doc) { T.sel = null; redrawTerrain(); renderTerrainPanels(); }
      return;
    }
  }
  const f = nearest(st.plan.footsteps, view, px, py, PICK_PX);
  if (!f) {
    T.sel = null;
    redrawTerrain();
    renderTerrainPanels();
    return;
  }
  const doc = await api("/api/terrain/candidates", { plan_id: st.plan_id, step: f.step }, "Finding the candidates");
  if (doc) {
    T.sel = doc.result;
    setTerrainState(doc.state);
  }
}

function setupTerrain() {
  const T = studio.terrain, canvas = $("t-canvas"), loupe = $("t-loupe");
  const mode = () => document.querySelector('input[name="t-mode"]:checked').value;
  canvas.addEventListener("pointerdown", (ev) => {
    if (!T.state || studio.inflight) return;
    const [px, py] = canvasPoint(canvas, ev);
    const view = terrainView(canvas, T.state);
    if (mode() === "draw") {
      T.stroke = [toM(view, px, py)];
      canvas.setPointerCapture(ev.pointerId);
    } else terrainClick(view, px, py);
  });
  canvas.addEventListener("pointermove", (ev) => {
    if (!T.stroke) return;
    const view = terrainView(canvas, T.state);
    const [px, py] = canvasPoint(canvas, ev);
    const last = toPx(view, ...T.stroke[T.stroke.length - 1]);
    if (Math.hypot(px - last[0], py - last[1]) >= 3) {
      T.stroke.push(toM(view, px, py));
      // Only the new segment: a full redraw per pointer move would lag behind the hand.
      const ctx = canvas.getContext("2d");
      ctx.beginPath();
      ctx.moveTo(...last);
      ctx.lineTo(px, py);
      ctx.strokeStyle = "#fff";
      ctx.lineWidth = 2;
      ctx.stroke();
    }
  });
  const finish = async () => {
    if (!T.stroke) return;
    const pts = T.stroke.map(([x, y]) => [Math.round(x * 1e4) / 1e4, Math.round(y * 1e4) / 1e4]);
    T.stroke = null;
    if (pts.length < 2) { redrawTerrain(); return; }
    await terrainPost("/api/terrain/body-path", { points: pts }, "Saving the body path");
    redrawTerrain();
  };
  canvas.addEventListener("pointerup", finish);
  canvas.addEventListener("pointercancel", finish);
  loupe.addEventListener("pointerdown", (ev) => {
    if (!T.loupe || studio.inflight) return;
    const [px, py] = canvasPoint(loupe, ev);
    terrainClick(T.loupe, px, py);
  });
  document.querySelectorAll('input[name="t-mode"]').forEach((r) =>
    r.addEventListener("change", () => { T.sel = null; redrawTerrain(); renderTerrainPanels(); }));
  $("t-feasible").addEventListener("change", redrawTerrain);
  $("t-board").addEventListener("change", () => ($("t-seed-label").hidden = $("t-board").value !== "procedural"));
  $("t-board-go").addEventListener("click", () => {
    const v = $("t-board").value;
    const name = v === "procedural" ? `procedural-${$("t-seed").value}` : v;
    terrainPost("/api/terrain/board", { board: name }, `Planning on board ${name}`);
  });
  $("t-learn").addEventListener("click", () => terrainPost("/api/terrain/learn", {}, "Learning and replanning"));
  $("t-undo").addEventListener("click", () => terrainPost("/api/terrain/undo", {}, "Undoing"));
  $("t-reset").addEventListener("click", () => terrainPost("/api/terrain/reset", {}, "Planning with the default weights"));
  $("t-walk").addEventListener("click", async () => {
    const doc = await terrainPost("/api/terrain/walk", {}, "Walking in MuJoCo");
    if (!doc) return;
    const w = doc.result.walk;
    const outcome = w.success
      ? `<span class="ok">crossed</span> in <b>${w.crossing_time.toFixed(1)} s</b> (simulated)`
      : w.fell
        ? `<span class="bad">fell</span> (${esc(w.fall_reason)}) after ${w.footsteps_done} of ${w.footsteps_planned} footsteps, at ${w.sim_time.toFixed(1)} s`
        : `<span class="bad">did not cross</span>: walked ${w.footsteps_done} of ${w.footsteps_planned} footsteps, trunk stopped at x = ${w.final_trunk_x} m (goal ${w.goal_x} m)`;
    $("t-walk-result").innerHTML = `<div id="t-walk-outcome">${outcome}</div><div>${w.slips} slips; ${w.wall_seconds.toFixed(1)} s of wall time${w.note ? "; " + esc(w.note) : ""}</div>`;
    const strip = $("t-strip");
    if (doc.result.strip) { strip.src = doc.result.strip; strip.hidden = false; } else strip.hidden = true;
  });
}

// --- gridworld --------------------------------------------------------------------------------
function gridPx() {
  const st = studio.gridworld.state;
  return $("g-canvas").width / st.world.size;
}
function roomOf(st, r, c) {
  const k = st.world.rooms_per_side, p = st.world.pitch;
  return Math.min(Math.floor(r / p), k - 1) * k + Math.min(Math.floor(c / p), k - 1);
}

function redrawGrid() {
  const G = studio.gridworld, st = G.state;
  if (!st) return;
  const canvas = $("g-canvas"), ctx = canvas.getContext("2d"), px = gridPx(), w = st.world, p = w.pitch, k = w.rooms_per_side;
  ctx.fillStyle = "#333";
  ctx.fillRect(0, 0, canvas.width, canvas.height);
  if (G.img) { ctx.imageSmoothingEnabled = false; ctx.drawImage(G.img, 0, 0, canvas.width, canvas.height); }
  const centre = ([r, c]) => [(c + 0.5) * px, (r + 0.5) * px];
  const roomCentre = (room) => [((room % k) * p + (p + 1) / 2) * px, (Math.floor(room / k) * p + (p + 1) / 2) * px];
  const poly = (pts, color, width) => {
    if (pts.length < 2) return;
    ctx.beginPath();
    pts.forEach(([x, y], i) => (i ? ctx.lineTo(x, y) : ctx.moveTo(x, y)));
    ctx.strokeStyle = color;
    ctx.lineWidth = width;
    ctx.lineJoin = "round";
    ctx.stroke();
  };
  const rooms = G.rooms || (st.advice.room_path && st.advice.room_path.rooms);
  if (rooms) {
    ctx.fillStyle = G.rooms ? "rgba(255,255,255,0.25)" : "rgba(224,64,251,0.18)";
    for (const room of rooms) ctx.fillRect((room % k) * p * px, Math.floor(room / k) * p * px, (p + 1) * px, (p + 1) * px);
    poly(rooms.map(roomCentre), G.rooms ? "#fff" : "#e040fb", 5);
  }
  poly(st.plan.path.map(centre), "#fff", 2);
  for (const m of st.advice.greedy) {
    if (!m.state || m.seed !== w.seed) continue;
    poly([centre(m.state), centre(m.chosen)], "#00e5ff", 3);
    const [x, y] = centre(m.chosen);
    ctx.fillStyle = "#00e5ff";
    ctx.beginPath(); ctx.arc(x, y, px / 2.5, 0, 2 * Math.PI); ctx.fill();
  }
  const [sx, sy] = centre(w.start);
  ctx.fillStyle = "#fff";
  ctx.fillRect(sx - px / 2, sy - px / 2, px, px);
  if (G.sel) {
    ctx.strokeStyle = "#ffeb3b";
    ctx.lineWidth = 2;
    ctx.strokeRect(G.sel[1] * px, G.sel[0] * px, px, px);
    ctx.strokeStyle = "rgba(255,235,59,0.7)";
    ctx.lineWidth = 1;
    for (const [dr, dc] of [[-1, 0], [1, 0], [0, -1], [0, 1]]) ctx.strokeRect((G.sel[1] + dc) * px + 1, (G.sel[0] + dr) * px + 1, px - 2, px - 2);
  }
}

function renderGridPanels() {
  const st = studio.gridworld.state, a = st.advice, f = st.fit;
  $("g-plan").innerHTML = `<div id="g-plan-summary">${esc(st.plan.weights)}: <b>${st.plan.path.length - 1}</b> steps through ${st.plan.room_path.length} rooms</div>`;
  const rp = a.room_path ? `${a.room_path.n_actions + 1} rooms${a.room_path.rooms ? "" : " (in another world)"}` : `none yet: draw one from room ${st.world.start_room} (top left) to room ${st.world.goal_room} (bottom right)`;
  $("g-advice").innerHTML =
    `<div>Room path: <span id="g-room-summary">${esc(rp)}</span></div><div>Greedy choices: <b id="g-n-greedy">${a.n_greedy}</b></div>` +
    `<div>Files: <code>${esc(st.files.room_path)}</code> ${st.files.room_path_saved ? "✓" : "–"}, <code>${esc(st.files.greedy)}</code> ${st.files.greedy_saved ? "✓" : "–"}</div>`;
  if (f) {
    const s = f.suboptimality, b = f.suboptimality_before;
    $("g-fit").innerHTML =
      `<div id="g-subopt">Suboptimality under the true reward: <b>${s.this_world.toFixed(3)}</b> on this world (was ${b.this_world.toFixed(3)}), ` +
      `<b>${s.heldout_mean.toFixed(3)}</b> on ${s.heldout.length} held-out worlds (was ${b.heldout_mean.toFixed(3)})</div>` +
      `<div>HAL (${f.mode}): ${f.iterations} QP iterations, converged ${f.converged}; cos(w, w*) = ${f.cosine_to_true}; fit ${f.fit_seconds.toFixed(2)} s</div>`;
  }
  const mode = document.querySelector('input[name="g-mode"]:checked').value;
  $("g-hint").textContent =
    mode === "rooms"
      ? "Drag through the rooms you would take, from the start room (white square, top left) to the goal room (green cell, bottom right)."
      : studio.gridworld.sel
        ? "Now click the neighbouring cell you would step to."
        : "Click a cell, then the neighbouring cell you would step to from it.";
}

async function loadGridImage() {
  const G = studio.gridworld, st = G.state, map = $("g-map").value;
  const key = `${st.world.seed}/${map}/${map === "learned" ? st.plan.weights + JSON.stringify(st.fit && st.fit.iterations) : ""}`;
  if (G.imgKey === key) return;
  G.imgKey = key;
  G.img = await loadImage(`/api/gridworld/heatmap.png?map=${encodeURIComponent(map)}&t=${Date.now()}`);
  redrawGrid();
}

function setGridState(state) {
  const G = studio.gridworld, sel = $("g-map");
  if (sel.options.length === 2)
    for (let i = 0; i < state.world.n_features; i++) sel.add(new Option(`feature f${i}`, `f${i}`));
  G.state = state;
  renderGridPanels();
  redrawGrid();
  loadGridImage();
}

async function gridPost(path, body, label) {
  const doc = await api(path, body, label);
  if (doc) setGridState(doc.state);
  return doc;
}

function setupGrid() {
  const G = studio.gridworld, canvas = $("g-canvas");
  const mode = () => document.querySelector('input[name="g-mode"]:checked').value;
  const cellAt = (ev) => {
    const [x, y] = canvasPoint(canvas, ev), px = gridPx();
    return [Math.floor(y / px), Math.floor(x / px)];
  };
  canvas.addEventListener("pointerdown", async (ev) => {
    if (!G.state || studio.inflight) return;
    const cell = cellAt(ev);
    if (mode() === "rooms") {
      G.rooms = [roomOf(G.state, ...cell)];
      canvas.setPointerCapture(ev.pointerId);
      redrawGrid();
      return;
    }
    if (!G.sel) { G.sel = cell; redrawGrid(); renderGridPanels(); return; }
    if (G.sel[0] === cell[0] && G.sel[1] === cell[1]) { G.sel = null; redrawGrid(); renderGridPanels(); return; }
    const state = G.sel;
    G.sel = null;
    await gridPost("/api/gridworld/greedy", { state, chosen: cell }, "Saving the greedy choice");
    redrawGrid();
    renderGridPanels();
  });
  canvas.addEventListener("pointermove", (ev) => {
    if (!G.rooms) return;
    const room = roomOf(G.state, ...cellAt(ev));
    if (room !== G.rooms[G.rooms.length - 1]) { G.rooms.push(room); redrawGrid(); }
  });
  const finish = async () => {
    if (!G.rooms) return;
    const rooms = G.rooms;
    G.rooms = null;
    await gridPost("/api/gridworld/room-path", { rooms }, "Saving the room path");
    redrawGrid();
  };
  canvas.addEventListener("pointerup", finish);
  canvas.addEventListener("pointercancel", finish);
  document.querySelectorAll('input[name="g-mode"]').forEach((r) => r.addEventListener("change", () => { G.sel = null; redrawGrid(); renderGridPanels(); }));
  $("g-map").addEventListener("change", loadGridImage);
  $("g-world-go").addEventListener("click", () => gridPost("/api/gridworld/world", { seed: Number($("g-seed").value) }, "Building the world"));
  $("g-learn").addEventListener("click", () => gridPost("/api/gridworld/learn", {}, "Learning and replanning"));
  $("g-undo").addEventListener("click", () => gridPost("/api/gridworld/undo", {}, "Undoing"));
}

// --- tabs and start ---------------------------------------------------------------------------
async function show(domain) {
  for (const d of ["terrain", "gridworld"]) {
    $(d).hidden = d !== domain;
    $("tab-" + d).setAttribute("aria-selected", String(d === domain));
  }
  if (!studio[domain].state) {
    const doc = await api(`/api/${domain}`, undefined, domain === "terrain" ? "Loading the board and planning" : "Building the world");
    if (doc) (domain === "terrain" ? setTerrainState : setGridState)(doc.state);
  }
  if (location.hash !== "#" + domain) history.replaceState(null, "", "#" + domain);
}

setupTerrain();
setupGrid();
// Ctrl+Z / Cmd+Z: undo the last advice of the domain on show.
document.addEventListener("keydown", (ev) => {
  if ((ev.ctrlKey || ev.metaKey) && ev.key === "z" && !studio.inflight && !(ev.target instanceof HTMLInputElement)) {
    ev.preventDefault();
    $($("terrain").hidden ? "g-undo" : "t-undo").click();
  }
});
document.querySelectorAll("nav button").forEach((b) => b.addEventListener("click", () => show(b.dataset.domain)));
window.addEventListener("hashchange", () => show(location.hash === "#gridworld" ? "gridworld" : "terrain"));
show(location.hash === "#gridworld" ? "gridworld" : "terrain");
