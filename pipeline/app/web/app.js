// Mimika live authoring page: builds the controls from /api/info, keeps the whole frame's
// state here and sends all of it on every change over /ws (the API in docs/live.md).
"use strict";

const $ = (id) => document.getElementById(id);
let info = null;
let ws = null;
let nextId = 1;
let shownId = 0;
let pending = false;
let state = null;

function initialState() {
  return {
    emotion: "", intensity: 1, blendWith: "", blendWeight: 0.5,
    aus: {}, channels: {}, frame: null,
    camera: { yaw: info.camera.yaw, pitch: info.camera.pitch, distance: info.camera.distance },
    lighting: info.render.lighting, mode: info.render.mode,
    hair: info.head.hair, beard: info.head.beard,
  };
}

function message(action) {
  const m = { id: nextId++, aus: state.aus, channels: state.channels, camera: state.camera,
    lighting: state.lighting, mode: state.mode, hair: state.hair, beard: state.beard };
  if (action) m.action = action;
  if (state.frame !== null) m.frame = state.frame;
  if (state.emotion) {
    m.emotion = state.emotion;
    m.intensity = state.intensity;
    if (state.blendWith) m.blend = { with: state.blendWith, weight: state.blendWeight };
  }
  return m;
}

function send(action) {
  if (!ws || ws.readyState !== WebSocket.OPEN) return;
  ws.send(JSON.stringify(message(action)));
}

// Many input events per frame of the display: send once per animation frame; the server
// drops a request that a newer one overtook anyway.
function changed() {
  if (pending) return;
  pending = true;
  requestAnimationFrame(() => { pending = false; send(); });
}

function slider(id, min, max, step, value, onInput, caption) {
  const label = document.createElement("label");
  const text = document.createElement("span");
  text.textContent = caption;
  const input = document.createElement("input");
  Object.assign(input, { type: "range", id, min, max, step, value });
  const out = document.createElement("output");
  out.id = id + "-out";
  const show = () => { out.textContent = Number(input.value).toFixed(step < 1 ? 2 : 0); };
  show();
  input.addEventListener("input", () => { show(); onInput(Number(input.value)); });
  input.showValue = show;
  label.append(text, input, out);
  return label;
}

function setSlider(id, value) {
  const input = $(id);
  if (!input || input === document.activeElement && input.matches(":active")) return;
  input.value = value;
  input.showValue && input.showValue();
}

function options(select, values, selected) {
  for (const v of values) {
    const o = document.createElement("option");
    o.value = o.textContent = v;
    select.append(o);
  }
  select.value = selected;
}

function setAu(key, value) {
  state.frame = null;
  if (value === 0 && !state.emotion) delete state.aus[key]; else state.aus[key] = value;
  changed();
}

function setChannel(name, value) {
  state.frame = null;
  value = Math.round(Math.min(1, Math.max(0, value)) * 100) / 100;
  if (value === 0) delete state.channels[name]; else state.channels[name] = value;
  setSlider("zone-" + name, value);
  changed();
}

function build() {
  $("title").textContent = `Mimika live: ${info.job} (${info.resolution.join("x")})`;
  const scrub = $("scrub");
  scrub.max = info.frames;
  scrub.addEventListener("input", () => {
    state.frame = Number(scrub.value);
    state.emotion = "";
    $("emotion").value = "";
    $("scrub-out").textContent = `${scrub.value} (${((scrub.value - 1) / info.fps).toFixed(2)} s)`;
    changed();
  });
  options($("emotion"), info.emotions, "");
  options($("blend-with"), info.emotions, "");
  $("emotion").addEventListener("change", (e) => {  // a preset is a fresh start: no AU overrides
    state.emotion = e.target.value;
    state.aus = {};
    state.frame = null;
    changed();
  });
  $("blend-with").addEventListener("change", (e) => { state.blendWith = e.target.value; changed(); });
  for (const [id, key] of [["intensity", "intensity"], ["blend-weight", "blendWeight"]]) {
    $(id).addEventListener("input", (e) => {
      state[key] = Number(e.target.value);
      $(id + "-out").textContent = state[key].toFixed(2);
      changed();
    });
  }
  const keyOf = {};
  for (const [pair, zone] of Object.entries(info.seed_keys)) keyOf[zone] = pair.toUpperCase();
  for (const zone of info.zones) {
    const hint = keyOf[zone] ? ` (${keyOf[zone][0]}/${keyOf[zone][1]})` : "";
    $("zones").append(slider("zone-" + zone, 0, 1, 0.01, 0, (v) => setChannel(zone, v), zone + hint));
  }
  $("key-help").textContent = Object.entries(info.seed_keys)
    .map(([pair, zone]) => `${pair[0].toUpperCase()}/${pair[1].toUpperCase()} ${zone}`).join(", ");
  for (const key of ["yaw", "pitch", "distance"]) {
    const [lo, hi] = key === "distance" ? [0.25, 1.5] : key === "pitch" ? [-60, 60] : [-90, 90];
    $("camera").append(slider("camera-" + key, lo, hi, key === "distance" ? 0.01 : 1,
      state.camera[key], (v) => { state.camera[key] = v; changed(); }, key));
  }
  options($("lighting"), info.lighting, state.lighting);
  options($("mode"), info.modes, state.mode);
  $("lighting").addEventListener("change", (e) => { state.lighting = e.target.value; changed(); });
  $("mode").addEventListener("change", (e) => { state.mode = e.target.value; changed(); });
  options($("hair"), info.head.hair_styles, state.hair);
  options($("beard"), info.head.beard_styles, state.beard);
  $("hair").addEventListener("change", (e) => { state.hair = e.target.value; changed(); });
  $("beard").addEventListener("change", (e) => { state.beard = e.target.value; changed(); });
  for (const region of info.regions) {
    const box = document.createElement("details");
    box.open = ["mouth", "brow", "head", "eyes"].includes(region);
    box.id = "region-" + region;
    const summary = document.createElement("summary");
    summary.textContent = region === "head" ? "head pose" : region === "eyes" ? "gaze" : region;
    box.append(summary);
    for (const au of info.aus.filter((a) => a.region === region)) {
      const row = document.createElement("div");
      row.className = "au";
      const name = document.createElement("div");
      name.className = "au-name";
      name.textContent = `AU ${au.number} ${au.name}`;
      row.append(name);
      const keys = au.needs_side ? ["L", "R"] : au.lateral ? ["", "L", "R"] : [""];
      for (const side of keys) {
        const key = side ? side + au.number : "AU" + au.number;
        row.append(slider("au-" + key, 0, 1, 0.01, 0, (v) => setAu(key, v), side || "both"));
      }
      box.append(row);
    }
    $("regions").append(box);
  }
  $("snapshot").addEventListener("click", () => send("snapshot"));
  $("save-yaml").addEventListener("click", () => send("save"));
  $("reset").addEventListener("click", reset);
  document.addEventListener("keydown", onKey);
}

function reset() {
  state = initialState();
  for (const input of document.querySelectorAll("input[id^=au-], input[id^=zone-]")) setSlider(input.id, 0);
  for (const key of ["yaw", "pitch", "distance"]) setSlider("camera-" + key, state.camera[key]);
  $("emotion").value = $("blend-with").value = "";
  $("lighting").value = state.lighting;
  $("mode").value = state.mode;
  $("hair").value = state.hair;
  $("beard").value = state.beard;
  changed();
}

function onKey(event) {
  if (event.ctrlKey || event.metaKey || event.altKey || event.target.tagName === "SELECT") return;
  const key = event.key.toLowerCase();
  if (key === "p") { send("snapshot"); return; }
  if (key === "x") { reset(); return; }
  for (const [pair, zone] of Object.entries(info.seed_keys)) {
    const step = key === pair[0] ? 0.1 : key === pair[1] ? -0.1 : 0;
    if (step) { event.preventDefault(); setChannel(zone, (state.channels[zone] || 0) + step); }
  }
}

function onFrame(m) {
  if (typeof m.id === "number" && m.id < shownId) return;  // an older request's image
  shownId = typeof m.id === "number" ? m.id : shownId;
  const view = $("view");
  view.src = "data:image/jpeg;base64," + m.jpeg;
  view.dataset.id = m.id;
  view.dataset.stage = m.stage;
  $("errors").textContent = "";
  const s = m.seconds;
  $("status").textContent = `${m.stage}: ${s.total.toFixed(2)} s (pose ${s.pose.toFixed(3)}, ` +
    `update ${s.update.toFixed(3)}, render ${s.render.toFixed(3)}) - ${m.label.emotion}`;
  if (state.frame !== null && m.pose) {  // a scrubbed frame: its AUs become the sliders'
    state.aus = { ...(m.pose.aus || {}) };
    state.channels = { ...(m.pose.channels || {}) };
    state.frame = null;
  }
  for (const input of document.querySelectorAll("input[id^=au-]")) {
    setSlider(input.id, m.label.aus[input.id.slice(3)] || 0);
  }
  const channels = (m.pose && m.pose.channels) || {};
  for (const zone of info.zones) setSlider("zone-" + zone, channels[zone] || 0);
}

function onMessage(event) {
  const m = JSON.parse(event.data);
  if (m.type === "frame") onFrame(m);
  else if (m.type === "error") $("errors").textContent = m.errors.join("\n");
  else if (m.type === "saved") {
    $("saved").textContent = "saved " + Object.values(m.files).join(", ") + " in " + m.folder;
    $("saved").dataset.files = JSON.stringify(m.files);
  } else if (m.type === "yaml") {
    $("saved").textContent = "saved " + m.path;
    $("saved").dataset.path = m.path;
  }
}

async function start() {
  info = await (await fetch("/api/info")).json();
  state = initialState();
  build();
  ws = new WebSocket(`ws://${location.host}/ws`);
  ws.addEventListener("open", () => { $("status").textContent = "connected"; send(); });
  ws.addEventListener("message", onMessage);
  ws.addEventListener("close", () => { $("status").textContent = "disconnected (is the server running?)"; });
}

start();
