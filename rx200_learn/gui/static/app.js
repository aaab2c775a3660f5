// RX200 control panel: polls /api/state, draws the camera views with their overlays, sends clicks and commands.
// Pixels sent to the server are those of the camera frames (canvas.width x canvas.height), not CSS pixels.
"use strict";

const $ = (id) => document.getElementById(id);
const VIEWS = ["colour", "depth", "rectified"];
const COLOURS = { red: "#e53935", orange: "#fb8c00", yellow: "#fdd835", green: "#43a047", blue: "#1e88e5",
  violet: "#8e24aa" };
let S = null;                 // the latest state
const images = {};            // view -> {img, seq}
const loading = {};           // view -> true while a frame is loading
const cursor = {};            // view -> [u, v] of the mouse (frame pixels)
let hoverBusy = false, lastRunId = null, tasksFilled = false, jointsFilled = false, messageTimer = null;

function showMessage(text, isError) {
  const m = $("message");
  m.textContent = text;
  m.className = "message show" + (isError ? " error" : "");
  clearTimeout(messageTimer);
  messageTimer = setTimeout(() => { m.className = "message"; m.textContent = ""; }, isError ? 9000 : 5000);
}

async function api(path, body) {
  const opts = body === undefined ? {} : { method: "POST", headers: { "Content-Type": "application/json" },
    body: JSON.stringify(body) };
  const r = await fetch(path, opts);
  const data = await r.json().catch(() => ({ error: `HTTP ${r.status}` }));
  if (!r.ok) throw new Error(data.error || `HTTP ${r.status}`);
  return data;
}

async function act(path, body, okText) {
  try {
    const res = await api(path, body || {});
    if (okText) showMessage(typeof okText === "function" ? okText(res) : okText, false);
    return res;
  } catch (e) {
    showMessage(e.message, true);
    return null;
  }
}

// ------------------------------------------------------------------------------------------------ drawing
function px(view, item, key) {
  // the pixel of an overlay item in a view (rectified views use the rect_* keys)
  return view === "rectified" ? item["rect_" + key] : item[key + (key === "pixel" ? "" : "_px")];
}

function dot(ctx, p, r, fill, stroke) {
  if (!p) return;
  ctx.beginPath();
  ctx.arc(p[0], p[1], r, 0, 2 * Math.PI);
  if (fill) { ctx.fillStyle = fill; ctx.fill(); }
  if (stroke) { ctx.strokeStyle = stroke; ctx.stroke(); }
}

function poly(ctx, pts, stroke, width, close) {
  if (!pts || pts.length < 2) return;
  ctx.beginPath();
  ctx.moveTo(pts[0][0], pts[0][1]);
  for (const p of pts.slice(1)) ctx.lineTo(p[0], p[1]);
  if (close) ctx.closePath();
  ctx.strokeStyle = stroke;
  ctx.lineWidth = width;
  ctx.stroke();
}

function label(ctx, text, p, colour, scale) {
  ctx.font = `${Math.round(13 * scale)}px sans-serif`;
  ctx.lineWidth = 3 * scale;
  ctx.strokeStyle = "rgba(0,0,0,0.75)";
  ctx.strokeText(text, p[0], p[1]);
  ctx.fillStyle = colour;
  ctx.fillText(text, p[0], p[1]);
}

function draw(view) {
  const c = $("view-" + view), im = images[view];
  const ctx = c.getContext("2d");
  if (!im) {
    ctx.fillStyle = "#333"; ctx.fillRect(0, 0, c.width, c.height);
    label(ctx, view === "rectified" ? "press Calibrate for the rectified view" : "waiting for the camera",
      [20, 40], "#ddd", c.width / Math.max(c.clientWidth, 1));
    return;
  }
  ctx.drawImage(im.img, 0, 0);
  if (!S) return;
  const k = c.width / Math.max(c.clientWidth, 1);  // frame pixels per screen pixel: overlays keep their size
  const rect = view === "rectified";
  if ($("show-grid").checked && S.grid) {
    const pts = rect ? S.grid.rect_px : S.grid.image_px;
    for (const p of pts) dot(ctx, p, 2.2 * k, "rgba(0,255,255,0.9)");
  }
  if ($("show-tags").checked && S.calibration && !rect) {
    for (const t of S.calibration.tags) {
      poly(ctx, t.corners_px, "#00e676", 2 * k, true);
      for (const p of t.reprojected_px) dot(ctx, p, 2.5 * k, null, "#ff1744");
      label(ctx, `tag ${t.id} (${t.error_px.toFixed(2)} px)`, [t.centre_px[0] + 14 * k, t.centre_px[1] - 10 * k],
        "#b9f6ca", k);
    }
  }
  if ($("show-detections").checked && S.detections) {
    for (const b of S.detections.blocks) {
      const corners = rect ? b.rect_corners_px : b.corners_px;
      const centre = rect ? b.rect_px : b.pixel;
      poly(ctx, corners, COLOURS[b.colour] || "#fff", 2.5 * k, true);
      dot(ctx, centre, 3 * k, "#fff");
      label(ctx, `${b.colour} ${b.size[0].toUpperCase()} ${deg(b.yaw_deg)}` +
        (b.level > 1 ? ` x${b.level}` : ""), [centre[0] + 8 * k, centre[1] + 22 * k], "#fff", k);
    }
  }
  if ($("show-detections").checked && S.detections) {
    for (const r of S.detections.rejected) {  // distractors: a grey cross and the reason
      const p = rect ? r.rect_px : r.pixel;
      if (!p || r.reason.startsWith("covered")) continue;  // a cube under another: its stack is labelled
      poly(ctx, [[p[0] - 6 * k, p[1] - 6 * k], [p[0] + 6 * k, p[1] + 6 * k]], "#bdbdbd", 2 * k, false);
      poly(ctx, [[p[0] - 6 * k, p[1] + 6 * k], [p[0] + 6 * k, p[1] - 6 * k]], "#bdbdbd", 2 * k, false);
      label(ctx, `${r.colour} ${r.shape}: not a cube`, [p[0] + 8 * k, p[1] + 16 * k], "#e0e0e0", k);
    }
  }
  if ($("show-state").checked && S.object_state) {  // the perceived object state: slot, seen / occluded / held
    const STATE_COLOURS = { seen: "#69f0ae", occluded: "#ffab40", held: "#40c4ff" };
    for (const o of S.object_state) {
      const p = rect ? o.rect_px : o.pixel;
      if (!p) continue;
      const col = STATE_COLOURS[o.status] || "#fff";
      ctx.beginPath();
      ctx.arc(p[0], p[1], 11 * k, 0, 2 * Math.PI);
      ctx.setLineDash(o.status === "occluded" ? [4 * k, 3 * k] : []);
      ctx.strokeStyle = col;
      ctx.lineWidth = 2.5 * k;
      ctx.stroke();
      ctx.setLineDash([]);
      label(ctx, `#${o.slot}${o.status === "seen" ? "" : " " + o.status}`, [p[0] - 12 * k, p[1] - 15 * k], col, k);
    }
  }
  if ($("show-teach").checked && S.teach && !rect) {
    S.teach.forEach((w) => {
      if (!w.pixel) return;
      dot(ctx, w.pixel, 5 * k, "rgba(255,64,129,0.85)", "#fff");
      label(ctx, `T${w.index}`, [w.pixel[0] + 7 * k, w.pixel[1] - 7 * k], "#ff80ab", k);
    });
  }
  if ($("show-plan").checked && S.plan) {
    const path = rect ? S.plan.path_rect_px : S.plan.path_px;
    if (path) poly(ctx, path, "rgba(255,235,59,0.9)", 2 * k, false);
    const placed = [];  // stages straight above each other share a pixel: stack their labels
    S.plan.stages.forEach((s, i) => {
      const p = rect ? s.rect_px : s.pixel;
      if (!p) return;
      const n = placed.filter((q) => Math.hypot(q[0] - p[0], q[1] - p[1]) < 12 * k).length;
      placed.push(p);
      dot(ctx, p, 5 * k, "#ff3d00", "#fff");
      label(ctx, `${i + 1} ${s.label}`, [p[0] + 8 * k, p[1] + (4 + 15 * n) * k], "#ffab91", k);
    });
  }
  const cur = cursor[view];
  if (cur) {
    ctx.strokeStyle = "rgba(255,255,255,0.8)"; ctx.lineWidth = k;
    ctx.beginPath();
    ctx.moveTo(cur[0] - 10 * k, cur[1]); ctx.lineTo(cur[0] + 10 * k, cur[1]);
    ctx.moveTo(cur[0], cur[1] - 10 * k); ctx.lineTo(cur[0], cur[1] + 10 * k);
    ctx.stroke();
  }
}

function loadFrames() {
  if (!S) return;
  for (const view of VIEWS) {
    const seq = S.frames[view];
    if (seq === undefined || loading[view] || (images[view] && images[view].seq >= seq)) continue;
    loading[view] = true;
    const img = new Image();
    img.onload = () => {
      const c = $("view-" + view);
      if (c.width !== img.naturalWidth || c.height !== img.naturalHeight) {
        c.width = img.naturalWidth; c.height = img.naturalHeight;
      }
      images[view] = { img, seq };
      loading[view] = false;
      draw(view);
    };
    img.onerror = () => { loading[view] = false; };
    img.src = `/api/frame/${view}.jpg?seq=${seq}`;
  }
}

// ------------------------------------------------------------------------------------------------ state
function fmt(v, d) { return v === null || v === undefined ? "-" : Number(v).toFixed(d); }
function deg(v) { return `${Math.round(v) || 0}\u00b0`; }  // whole degrees, never "-0"

function render() {
  const s = S;
  $("backend-select").value = s.backend.name || "sim";
  $("backend-info").textContent = s.backend.camera ? `camera ${s.backend.camera[0]}x${s.backend.camera[1]}` +
    (s.backend.error ? ` \u2014 ${s.backend.error}` : "") : (s.backend.error || "");
  const busy = $("busy");
  busy.textContent = s.busy || "idle";
  busy.className = "pill " + (s.busy ? "busy" : "idle");
  const frac = s.progress && s.progress.fraction !== undefined ? s.progress.fraction : (s.busy ? 0.05 : 0);
  $("progress-bar").style.width = `${Math.round(100 * frac)}%`;
  $("progress-text").textContent = s.busy ? [s.progress.stage, s.progress.index ? `${s.progress.index}/${s.progress.of}` : "",
    s.progress.score !== undefined ? `score ${s.progress.score}` : ""].filter(Boolean).join(" ") : "";
  $("stop").disabled = !s.busy;
  for (const id of ["move-joints", "sleep", "grip-open", "grip-close", "repeat", "new-scene", "run-task"])
    $(id).disabled = !!s.busy;
  const sim = s.backend.name === "sim";
  $("new-scene").disabled = !!s.busy || !sim;
  $("run-task").disabled = !!s.busy;
  $("torque-row").style.display = sim ? "none" : "flex";

  // calibration
  const cal = s.calibration;
  if (cal) {
    let t = `${cal.tag_family}: ${cal.tags.length} tags [${cal.tag_ids.join(", ")}], reprojection rms ` +
      `${cal.reprojection_rms_px.toFixed(3)} px, max ${cal.reprojection_max_px.toFixed(3)} px; camera at ` +
      `(${cal.camera_position_mm.map((v) => v.toFixed(0)).join(", ")}) mm, tilt ${cal.camera_tilt_deg.toFixed(1)}\u00b0`;
    if (cal.sim_truth_error) t += `; vs the simulator's true camera: ${cal.sim_truth_error.position_mm.toFixed(2)} mm, ` +
      `${cal.sim_truth_error.rotation_deg.toFixed(3)}\u00b0`;
    $("calib-result").textContent = t;
    $("calib-result").className = "small";
  }
  // arm
  const a = s.arm;
  if (a && a.q_deg) {
    const rows = $("joint-rows");
    if (!rows.children.length) {
      s.joint_names.forEach((n, i) => {
        const lim = s.joint_limits_deg ? `${s.joint_limits_deg[0][i]} .. ${s.joint_limits_deg[1][i]}` : "";
        const tr = document.createElement("tr");
        tr.innerHTML = `<td>${n}</td><td id="jm-${i}"></td><td id="jt-${i}"></td>` +
          `<td><input id="joint-${i}" type="number" step="1" title="limits ${lim} deg"></td>`;
        rows.appendChild(tr);
      });
    }
    a.q_deg.forEach((v, i) => { $("jm-" + i).textContent = fmt(v, 1); $("jt-" + i).textContent = fmt(a.target_deg[i], 1); });
    if (!jointsFilled) { a.q_deg.forEach((v, i) => { $("joint-" + i).value = v.toFixed(1); }); jointsFilled = true; }
    $("gripper-readout").textContent = `command ${a.gripper_command.toFixed(2)}, measured ${a.gripper_measured.toFixed(2)} ` +
      `(${a.gripper_gap_mm.toFixed(0)} mm)`;
    const tl = a.tool;
    $("tool-readout").textContent = `x ${fmt(tl.x, 1)}  y ${fmt(tl.y, 1)}  z ${fmt(tl.z, 1)} mm, pitch ${fmt(tl.pitch_deg, 1)}\u00b0, ` +
      `roll ${fmt(tl.roll_deg, 1)}\u00b0`;
  }
  $("click-hint").textContent = !cal ? "(calibrate, then click to grab / drop)" :
    s.holding ? "\u2014 holding a cube: click where to drop it" : "\u2014 click a cube to grab it";
  // teach
  $("teach-list").innerHTML = s.teach.map((w) => `<li>(${w.tool.x.toFixed(0)}, ${w.tool.y.toFixed(0)}, ` +
    `${w.tool.z.toFixed(0)}) mm, gripper ${w.gripper ? "open" : "closed"} <span class="muted">[${w.q_deg.join(", ")}]\u00b0</span></li>`).join("");
  // tasks
  if (!tasksFilled && s.tasks) {
    $("task-select").innerHTML = s.tasks.map((t) => `<option>${t}</option>`).join("");
    if (s.scene.task) { $("task-select").value = s.scene.task; $("level").value = s.scene.level; $("seed").value = s.scene.seed; }
    tasksFilled = true;
  }
  $("scene-info").textContent = s.scene.task ? `scene: ${s.scene.task} level ${s.scene.level} seed ${s.scene.seed}: ` +
    `${s.scene.instruction}` : "";
  // record
  const rec = s.record;
  $("record").disabled = !rec.available || rec.running || !sim;
  $("record-status").textContent = !rec.available ? rec.reason : rec.running ? `recording to ${rec.dataset}` :
    rec.dataset ? `last dataset: ${rec.dataset} (exit code ${rec.returncode})` : "ready";
  $("record-lines").textContent = rec.lines.join("\n");
  // plan, detections
  $("plan-list").innerHTML = s.plan ? `<li class="muted">${s.plan.kind}: ${s.plan.note}</li>` + s.plan.stages.map((st) =>
    `<li>${st.label}: (${st.tool_mm.map((v) => v.toFixed(0)).join(", ")}) mm` +
    (st.gripper !== null ? `, then gripper ${st.gripper ? "open" : "close"}` : "") + "</li>").join("") : "";
  $("det-rows").innerHTML = s.detections.blocks.map((b) => `<tr><td>${b.colour}</td><td>${b.size}</td>` +
    `<td>(${b.position_mm.map((v) => v.toFixed(0)).join(", ")}) mm</td><td>${deg(b.yaw_deg)}</td>` +
    `<td>${b.level > 1 ? "stack " + b.level : ""}</td></tr>`).join("");
  // last run
  if (s.last_run && s.last_run.id !== lastRunId) {
    lastRunId = s.last_run.id;
    $("plot-joints").src = `/api/plot/joints.png?run=${lastRunId}`;
    $("plot-path").src = `/api/plot/path.png?run=${lastRunId}`;
    const r = s.last_run.result || {};
    $("run-name").textContent = `${s.last_run.name}: ${r.status || ""} (${s.last_run.duration_s} s)`;
    if (s.last_run.name.startsWith("expert")) $("task-result").textContent = r.message || r.error || r.status;
  }
  $("log").innerHTML = s.log.slice().reverse().map((l) => `<li class="${l.level}">${l.time} ${l.message}</li>`).join("");
  for (const v of VIEWS) draw(v);
}

async function poll() {
  try {
    S = await api("/api/state");
    render();
    loadFrames();
  } catch (e) {
    $("busy").textContent = "no connection";
  }
  setTimeout(poll, 200);
}

// ------------------------------------------------------------------------------------------------ mouse
function framePixel(view, ev) {
  const c = $("view-" + view);
  const r = c.getBoundingClientRect();
  return [(ev.clientX - r.left) * c.width / r.width, (ev.clientY - r.top) * c.height / r.height];
}

async function hover(view, ev) {
  const p = framePixel(view, ev);
  cursor[view] = p;
  draw(view);
  if (hoverBusy || !S || !S.calibration) {
    if (!S || !S.calibration) $("cursor-readout").textContent = "calibrate to see world coordinates";
    return;
  }
  hoverBusy = true;
  try {
    const w = await api(`/api/world?view=${view}&u=${p[0].toFixed(1)}&v=${p[1].toFixed(1)}`);
    $("cursor-readout").textContent = `(${w.x.toFixed(0)}, ${w.y.toFixed(0)}, ${w.z.toFixed(0)}) mm` +
      (w.block ? ` \u2014 ${w.block}` : "") + (w.on_board ? "" : " (off the board)");
  } catch (e) {
    $("cursor-readout").textContent = e.message;
  } finally {
    hoverBusy = false;
  }
}

for (const view of VIEWS) {
  const c = $("view-" + view);
  c.addEventListener("mousemove", (ev) => hover(view, ev));
  c.addEventListener("mouseleave", () => { delete cursor[view]; draw(view); });
  c.addEventListener("click", async (ev) => {
    const p = framePixel(view, ev);
    const plan = await act("/api/click", { view, u: p[0], v: p[1] },
      (r) => `${r.kind}: ${r.note} (${r.stages.length} waypoints)`);
    if (plan && S) { S.plan = plan; draw(view); }
  });
}

// ------------------------------------------------------------------------------------------------ buttons
$("calibrate").onclick = async () => {
  $("calibrate").disabled = true;
  $("calib-result").textContent = "calibrating...";
  const r = await act("/api/calibrate", {}, (res) => res.pending ? res.message :
    `calibrated: reprojection rms ${res.reprojection_rms_px.toFixed(3)} px`);
  if (!r) $("calib-result").textContent = "calibration failed (see the message above)";
  $("calibrate").disabled = false;
};
$("stop").onclick = () => act("/api/stop", {}, "stopping");
$("teach").onclick = () => act("/api/teach", {}, (r) => `waypoint ${r.waypoints} taught`);
$("repeat").onclick = () => act("/api/repeat", {}, (r) => `repeating ${r.stages.length} waypoints`);
$("clear").onclick = () => act("/api/clear", {}, "waypoints cleared");
$("move-joints").onclick = () => act("/api/joints", { deg: [0, 1, 2, 3, 4].map((i) => Number($("joint-" + i).value)) },
  "moving");
$("copy-joints").onclick = () => { if (S) S.arm.q_deg.forEach((v, i) => { $("joint-" + i).value = v.toFixed(1); }); };
$("sleep").onclick = () => act("/api/sleep", {}, "to the sleep pose");
$("grip-open").onclick = () => act("/api/gripper", { open: true });
$("grip-close").onclick = () => act("/api/gripper", { open: false });
$("torque-off").onclick = () => act("/api/torque", { on: false }, "torque off: move the arm by hand, press Teach");
$("torque-on").onclick = () => act("/api/torque", { on: true }, "torque on");
const taskArgs = () => ({ task: $("task-select").value, level: Number($("level").value), seed: Number($("seed").value) });
$("new-scene").onclick = () => act("/api/scene", taskArgs(), "new scene");
$("run-task").onclick = () => {
  $("task-result").textContent = "running...";
  act("/api/task", { ...taskArgs(), mover: $("mover").value }, `${$("mover").value} running`);
};
$("record").onclick = () => act("/api/record", { ...taskArgs(), episodes: Number($("episodes").value) },
  (r) => `recording to ${r.dataset}`);
$("backend-select").onchange = (ev) => act("/api/backend", { name: ev.target.value }, `switching to ${ev.target.value}...`);
for (const id of ["show-detections", "show-state", "show-grid", "show-tags", "show-plan", "show-teach"])
  $(id).onchange = () => VIEWS.forEach(draw);

VIEWS.forEach(draw);
poll();
