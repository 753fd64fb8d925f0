// The page's wiring: the panels and charts, built once at load, and the messages routed socket → state →
// charts/panels. The session lifecycle (join, reconnect, another session, pagehide) is life.js's: `life.sid`
// is the one joined session and `life.send` its one socket.

import { createApi } from "./api.js";
import { createSocket } from "./socket.js";
import { createSessionLife } from "./life.js";
import { createState } from "./state.js";
import { controlsFromSchema } from "./controls.js";
import { createChartSet, chartContext } from "./chartset.js";
import { createParamPanel } from "./ui/params.js";
import { createLanePanel } from "./ui/lanes.js";
import { createMetricsTable } from "./ui/metrics.js";
import { createRunsPanel } from "./ui/runs.js";
import { createTunePanel } from "./ui/tune.js";
import { createLog } from "./ui/log.js";
import { createDisturbPanel } from "./ui/disturb.js";
import { disturbanceText } from "./disturbs.js";
import { createTransport } from "./ui/transport.js";
import { notify, errorText, guard, confirmReset } from "./ui/toast.js";
import { createConnectionStatus, createMessageFeedback } from "./ui/connection.js";
import { setupTabs, fillPresets, showWatch, waitReady, presetChart, pageMessage } from "./ui/page.js";
import { createSceneView } from "./ui/scene.js";
import { createRoleView, lockForWatcher } from "./ui/role.js";
import { createFold } from "./ui/fold.js";
import { createViewTools } from "./ui/view.js";
import { createStabilityPanel } from "./ui/stability.js";
import { createExplain } from "./ui/explain.js";
import { createLessonPanel } from "./ui/lessons.js";
import { createHandout } from "./ui/history.js";
import { createReportPanel } from "./ui/report.js";
import { addExportButtons } from "./ui/export.js";
import { decodeShare, configOf } from "./teach/share.js";
import { discardPrompt, seekPrompt } from "./wording.js";

const $ = (id) => document.getElementById(id);
const token = new URLSearchParams(location.search).get("token");
const api = createApi(token);
const store = createState();
const S = store.state;
let overlay = null;
let baseline = null;
let baselineFor = undefined;
let limits = { max_lanes: 8 };
let layoutKey = "";
let uiQueued = false;
const TAB_SESSION = "omr.tab-session";
const presetWindows = new Map(); // preset name → its default metrics window (after the start transient)
let catalogue = []; // the metric catalogue (GET /api/schema `metrics`), for the report's tables

const canControl = () => S.role !== "watch";
const lanes = () => S.lanes;
const cfg = () => S.session?.config;
const life = createSessionLife({
  connect: (id, handlers) => createSocket(id, handlers, token),
  onMessage: (m) => onMessage(m),
  onState: (state, info) => onSocketState(state, info),
  remember: (id) => {
    sessionStorage.setItem(TAB_SESSION, id); // this tab's session: opening "/" again in the tab comes back to it
    history.replaceState(null, "", `/s/${id}${token ? `?token=${encodeURIComponent(token)}` : ""}`);
  },
  detach: () => scene.detach(), // the viewer lets go of the old session before it may be deleted
  leave: (old) => leave(old),
});
const send = (type, fields) => life.send(type, fields);
const laneName = (j) => S.lanes[j]?.name ?? `lane ${j}`;

/** Where a seek happens: keep (default, Escape) or drop the changes recorded after its target. */
async function dropLater(t) {
  const question = seekPrompt(S.events, t, paramLabel);
  return !!question && confirmReset(question, "Drop them", "Keep them");
}

/** Ask before the current run is thrown away (reset, preset): the one rule of wording.js. */
async function mayDiscard(action, ok) {
  const question = discardPrompt(S, action);
  return !question || confirmReset(question, ok);
}

let explain = null;
const fold = createFold($("charts"), $("chart-fold"), { present: () => $("btn-presenter").click() });
const tabs = setupTabs(() => (charts.resize(), explain?.resize(), fold.schedule(true)), (name) => (charts.invalidate(name), explain?.shown(), fold.schedule(true)));
const viewOpts = {};
const ctx = { ...chartContext(S, () => overlay, viewOpts), label: (e) => paramLabel(e) }; // markers: the panel's labels
const charts = createChartSet(ctx, { visible: tabs.chartVisible, onZoom: (z) => viewOpts.onZoom?.(z) });
const transport = createTransport({ send, state: () => S, canControl, mayDiscard, dropLater });
const metrics = createMetricsTable($("metrics"), $("metrics-window"), $("metrics-mode"), {
  reset: () => send("reset"), restart: (j) => send("restart_lane", { lane: j }), canControl,
  redraw: () => {
    queueUi();
    charts.push(); // the autoscale may start at the new window
  },
});
Object.assign(viewOpts, createViewTools({
  rebuild: (name) => (name ? charts.rebuild(name, S.lanes) : charts.build(S.lanes)),
  resize: () => charts.resize(), resetZoom: () => charts.resetZoom(), tMin: () => metrics.tMin(),
}));
const scene = createSceneView({ send, canControl, lanes, token, playing: () => S.status === "running" });
const stability = createStabilityPanel($("stability"));
const labels = new Map(); // "scope:path" → the panel's label (controls.js, from the schema)
const paramLabel = (e) => (e.kind === "disturb" ? disturbanceText(e.disturbance) : e.kind === "restart" ? "restart" : labels.get(`${e.scope ?? (e.lane === null || e.lane === undefined ? "scenario" : "lane")}:${e.path}`) ?? e.path);
const log = createLog($("log"), $("log-count"), laneName, paramLabel);
let loggedSid = null;
const role = createRoleView($("role"), $("btn-watch-link"), { watchLink: () => api.watchLink(life.sid) });
let params = null;
let handout = null;
let disturb = null;
explain = createExplain({
  ctx, api, sid: () => life.sid, lanes, visible: tabs.chartVisible, send, canControl, laneName, state: () => S,
  showTab: () => tabs.showChart("explain"),
});
const lessons = createLessonPanel($("lessons"), {
  api, preset: () => S.session?.preset ?? null, laneName, running: () => ({ t: S.t, events: S.events.length }), canControl,
  loadPreset: (name) => newSession(name),
  showChart: (name) => (explain.views.includes(name) ? (tabs.showChart("explain"), explain.open(name)) : tabs.showChart(name)),
  set: (c) => send("set", c.scope === "lane" ? { scope: "lane", lane: c.lane, path: c.path, value: c.value } : { scope: "scenario", path: c.path, value: c.value }),
});
const reportPanel = createReportPanel($("share"), {
  api, sid: () => life.sid, lanes, setOverlay, join: (id, r) => join(id, r), maxBytes: () => limits.max_upload_bytes ?? 268435456, canControl,
  ring: () => S.ring, window: () => presetWindows.get(S.session?.preset) ?? null, now: () => S.t,
  catalogue: () => catalogue,
});
addExportButtons(document.querySelector("#xy-card .card-head"), () => $("xy-card"), () => "XY paths");
addExportButtons(document.querySelector("#charts-card .card-head"), () => $("charts"), () => document.querySelector('[data-tabs="charts"] [aria-selected="true"]')?.textContent.trim() || "charts");

const lanePanel = createLanePanel($("lanes"), {
  lanes, config: cfg, maxLanes: () => limits.max_lanes, canControl,
  patch: guard("Lane change refused", (j, body) => api.patchLane(life.sid, j, body)),
  add: guard("Could not add the lane", (body) => api.addLane(life.sid, body)),
  remove: guard("Could not remove the lane", (j) => api.removeLane(life.sid, j)),
  set: (j, path, value) => send("set", { scope: "lane", lane: j, path, value }),
  restart: (j) => send("restart_lane", { lane: j }),
});
const tune = createTunePanel($("tune"), { api, sid: () => life.sid, lanes, window: () => presetWindows.get(S.session?.preset) ?? null });
const runs = createRunsPanel($("runs"), { api, sid: () => life.sid, join: (id, r) => join(id, r), setOverlay, replay: () => life.replay, canControl });

function setOverlay(o) {
  overlay = o;
  charts.build(S.lanes);
}

function updateUi() {
  uiQueued = false;
  transport.update();
  lanePanel.update();
  stability.update(S.lanes, S.margins);
  metrics.update(S.lanes, { ring: S.ring, t: S.t, status: S.status, window: +$("window").value, config: cfg() });
  document.body.dataset.t = String(S.t);
  document.body.dataset.samples = String(S.ring?.total ?? 0);
}
function queueUi() {
  if (uiQueued) return;
  uiQueued = true;
  requestAnimationFrame(updateUi);
}

/** Re-read the session after a cosmetic lane change (rename, colour, hide) and redraw what shows lanes. */
const refreshSession = guard("Could not refresh the session", async () => {
  store.applySession(await api.session(life.sid));
  onLayout();
});

const laneKey = () => S.lanes.map((l) => `${l.index}|${l.name}|${l.colour}|${l.hidden}|${l.controller}`).join(";");

let locked = false;
function onLayout() {
  document.body.classList.toggle("watch-only", !canControl());
  if (!canControl() && !locked) {
    locked = true; // the role comes with the link's token: a watcher's page stays one
    lockForWatcher([$("sidebar"), $("error-gain")]);
  }
  $("preset").disabled = !canControl();
  $("preset").title = canControl() ? "" : "Watch link: only the teacher loads presets";
  role.show(S.role, life.sid);
  const key = laneKey();
  if (key !== layoutKey) {
    layoutKey = key;
    const sel = $("mf-lane");
    sel.replaceChildren(...S.lanes.filter((l) => l.controller !== "smc").map((l) => new Option(l.name, l.index)));
    charts.build(S.lanes);
    fold.schedule(true);
    params?.build();
    explain.build();
    handout?.render();
  }
  lanePanel.render();
  disturb?.render();
  if (canControl()) tune.refresh();
  charts.legend($("xy-legend"), S.lanes);
  updateUi();
}

async function onHello() {
  performance.mark("omr-hello");
  if (loggedSid !== life.sid) {
    loggedSid = life.sid; // a reload or another session: its recorded changes; a reconnect keeps the log
    log.fill(S.events);
  }
  if (S.session.preset !== baselineFor) {
    baselineFor = S.session.preset;
    baseline = baselineFor ? (await api.preset(baselineFor).catch(() => null))?.config ?? null : null;
    $("preset").value = baselineFor || "custom";
    metrics.setTransient(presetWindows.get(baselineFor));
    showWatch(baselineFor);
    if (presetChart(baselineFor)) tabs.showChart(presetChart(baselineFor));
  }
  transport.hold(null); // the session's state is here: the transport follows it
  if (S.session.viewer) scene.showSoon(life.sid, charts.afterFirstDraw);
  else scene.none(); // a server without the 3D scene (--no-scene)
  if (S.session.replay) life.replay = S.session.replay;
  if (canControl()) runs.refresh(); // the run library is for controllers only
  else runs.watchOnly();
  if (autoRun && S.status === "ready") {
    autoRun = false;
    send("run_to_end");
  }
  runs.showReplay();
  const same = layoutKey === laneKey();
  onLayout();
  if (same) {
    charts.push();
    params?.refresh(true);
  }
  transport.setGain(S.view.error_gain);
  explain.refreshDynamics();
  lessons.refresh();
  if (canControl()) reportPanel.refreshRuns();
  scene.setView(S.view);
}

/** The "changed" baseline: the preset, except that a lane added to the session compares with its own start
 * (from the server, lanes[j].start: it holds after a reload and for every client). */
function laneBaseline() {
  if (!baseline && !S.lanes.some((l) => l.start)) return null;
  return { ...baseline, lanes: (cfg()?.lanes || []).map((_, j) => S.lanes[j]?.start ?? baseline?.lanes?.[j]) };
}

function onMessage(m) {
  const type = store.apply(m);
  handout?.onMessage(m);
  if (type === "frame" || type === "resync" || type === "plan") explain.push();
  if (type === "event" && m.path === "H") explain.refreshDynamics();
  if (type === "event") {
    explain.onEvent(m);
    if (m.kind === "disturb") disturb?.update();
  }
  if (type === "hello" || type === "resync") explain.setSession(S.session);
  if (type === "frame") {
    scene.seen(m.wall);
    charts.push(m);
    queueUi();
  } else if (type === "hello") onHello();
  else if (type === "resync") {
    charts.push();
    queueUi();
  } else if (type === "rules" || type === "plan") charts.push();
  else if (type === "event") {
    onEvent(m);
    if (m.kind === "view") scene.setView(S.view);
  }
  else if (type === "error") onError(m);
}

const { onEvent, onError } = createMessageFeedback({
  log, laneName, queueUi, refreshSession, params: () => params, diverged: () => S.lanes.some((l) => l.status === "diverged"),
});

let recovering = false;
let goneWhy = null; // the proxy's sentence when the session's worker or host stopped
const onSocketState = createConnectionStatus($("conn"), {
  opened: () => send("subscribe", { decimation: 1, window: 30, max_points: 6000 }),
  // After two failed reconnects ask whether the session still exists; a restarted server forgot it (404), or
  // the worker or host that held it stopped (410 from the proxy in front, docs/deploy.md: its message says so).
  stillThere: async () => {
    const lost = life.sid;
    try {
      await api.session(lost);
      return true;
    } catch (e) {
      goneWhy = e.status === 410 ? e.message : null;
      return (e.status !== 404 && e.status !== 410) || lost !== life.sid;
    }
  },
  lost: () => {
    S.status = "offline"; // short: the metrics table shows it per lane too
    queueUi();
  },
  gone: async () => {
    if (recovering) return;
    recovering = true;
    const old = S.session;
    const reopen = old && (await confirmReset(
      `The server no longer knows session ${old.id.slice(0, 8)}… (${goneWhy || "it restarted or the session expired"}): links to it, watch links you shared included, no longer work. Reopen its settings (${old.lanes.length} lanes with their current parameters) in a new session starting at t = 0, or start fresh from ${old.preset ? `the preset “${old.preset}”` : "the defaults"}? Either way, share the new link again.`,
      "Reopen its settings", "Start fresh"));
    await openSession(reopen ? { config: old.config } : old?.preset ? { preset: old.preset } : {});
    recovering = false;
  },
});

/** Leave the current session for another one; drop it on the server if it is untouched and unwatched. */
function leave(old) {
  if (!old) return;
  api.session(old).then((s) => (s.clients <= 1 && s.step === 0 ? api.deleteSession(old) : null)).catch(() => {});
}

/** A missing or wrong token (401): the server's message, plainly, and nothing else is tried. */
function denied(e) {
  role.denied();
  document.body.classList.add("watch-only");
  Object.assign($("conn"), { textContent: "refused" }).dataset.level = "bad";
  Object.assign($("status"), { textContent: "no session" }).dataset.level = "idle";
  transport.hold(e.message);
  $("preset").disabled = true;
  Object.assign($("scene-msg"), { textContent: e.message, hidden: false });
  notify("error", e.message, { key: "conn", timeout: 0 });
}

let autoRun = false;
async function join(id, r = null) {
  autoRun = !!r; // an imported or loaded run: show it at once by running it to the end
  layoutKey = "";
  life.join(id, r);
}

const newSession = (preset) => openSession(preset && preset !== "custom" ? { preset } : {});

/** The page has no session: say why at the top of the page, with what to do (retry: "Try again"). */
function noSession(text, retry = null) {
  Object.assign($("status"), { textContent: "no session" }).dataset.level = "bad";
  transport.hold("No session: the message at the top of the page says why and what to do");
  $("scene-msg").textContent = "no session";
  pageMessage(text, retry);
}

/** The server is full (409 limit on create): say so at the top of the page, with what to do. */
function full(e, body) {
  const max = e.allowed?.max ?? limits.max_sessions;
  noSession(`The server is full: it runs at most ${max} sessions at once and all are in use, so this page has none. Close dashboard tabs you no longer use (an idle session also closes by itself after a while), ask the teacher for a watch link, or try again in a minute.`,
    async () => !!(await openSession(body)));
}

/** Create a session (body: {preset} or {config} or {}) and join it; true when joined. */
const openSession = guard("Could not create a session", async (body) => {
  let s;
  try {
    s = await api.createSession(body);
  } catch (e) {
    if (e.code === "unauthorized") return denied(e);
    if (e.code === "limit" && e.field === "sessions") return full(e, body);
    if (e.code !== "forbidden") throw e;
    notify("warn", "This is a watch link: only the teacher starts sessions. Open the session link you were given (/s/…?token=…) to watch.", { timeout: 0 });
    return;
  }
  performance.mark("omr-session-created");
  await join(s.id);
  return true;
});

/** This tab's session (sessionStorage) if the server still has it: reopening "/" in a tab uses no new one. */
async function tabSession() {
  const id = sessionStorage.getItem(TAB_SESSION);
  if (!id) return null;
  try {
    return (await api.session(id)).id;
  } catch {
    sessionStorage.removeItem(TAB_SESSION);
    return null;
  }
}

/** Resolve once the tab is shown: a tab opened in the background makes its session when first looked at. */
const shown = () => new Promise((done) => {
  if (document.visibilityState === "visible") return done();
  document.addEventListener("visibilitychange", function seen() {
    if (document.visibilityState !== "visible") return;
    document.removeEventListener("visibilitychange", seen);
    done();
  });
});

/** A share link (?share=…): the preset's config with the link's difference, as a new session; true when joined.
 * A link that fails makes no session (reloading it must not fill the server): the page says what failed. */
async function openShared(text) {
  try {
    const share = decodeShare(text);
    const base = share.p ? (await api.preset(share.p)).config : null;
    const s = await api.createSession({ config: configOf(share, base) });
    await join(s.id);
    notify("ok", "Opened the shared configuration as a new session.");
    return true;
  } catch (e) {
    if (e.code === "unauthorized") return denied(e);
    const passing = ["network", "starting"].includes(e.code) || (e.code === "limit" && e.field === "sessions");
    noSession(`This share link cannot be opened: ${errorText(e)}. No session was started. ${passing ? "Try again in a minute, or" : "Ask whoever shared it for the link again (it may have been cut short), or"} open ${location.origin}/ for a new session.`,
      passing ? () => openShared(text) : null);
    return false;
  }
}

async function boot() {
  const health = await waitReady(api, transport.hold);
  performance.mark("omr-health");
  limits = { ...limits, ...(health.limits || {}) };
  const [schema, presets] = await Promise.all([api.schema(), api.presets()]);
  for (const p of presets) presetWindows.set(p.name, p.metrics_window);
  catalogue = schema.metrics;
  metrics.setCatalogue(catalogue);
  performance.mark("omr-schema");
  const controls = controlsFromSchema(schema);
  for (const c of controls) labels.set(`${c.scope}:${c.path}`, c.label);
  params = createParamPanel($("params"), {
    controls, config: cfg, lanes, baseline: laneBaseline, canControl,
    send: (scope, lane, path, value, drag) => send("set", { scope, ...(scope === "lane" ? { lane } : {}), path, value, ...(drag ? { drag } : {}) }),
  });
  disturb = createDisturbPanel($("disturb"), { schema: schema.schema, send, lanes, events: () => S.events, canControl });
  handout = createHandout({ bar: $("history-bar"), panel: $("share") }, {
    send, isMine: (cid) => life.isMine(cid), lanes, config: cfg, baseline: () => baseline, preset: () => S.session?.preset ?? null,
    livePaths: () => schema.live?.lane ?? [], canControl,
  });
  lessons.load();
  fillPresets(presets, async (name, label) => {
    if (name === "custom") return notify("info", "Custom: change any parameter; the preset name is kept as the starting point.");
    if (!(await mayDiscard(`Load “${label}”`, "Load preset"))) {
      $("preset").value = S.session?.preset || "custom";
      return;
    }
    await newSession(name);
  });
  const shared = new URLSearchParams(location.search).get("share");
  if (shared !== null) return openShared(shared);
  const m = /^\/s\/([\w.-]+)/.exec(location.pathname);  // [TAG.]TOKEN (docs/protocol.md §1)
  if (m) {
    try {
      await api.session(m[1]);
      return join(m[1]);
    } catch (e) {
      if (e.code === "unauthorized") return denied(e);
      notify("warn", `Session ${m[1].slice(0, 8)}… is not available (${errorText(e)}); starting a new one.`);
    }
  }
  const preset = new URLSearchParams(location.search).get("preset") || undefined;
  const mine = !preset && (await tabSession());
  if (mine) return join(mine);
  await shown();
  await newSession(preset);
}

for (const id of ["wheel", "window"]) $(id).addEventListener("change", () => charts.build(S.lanes));
$("mf-lane").addEventListener("change", () => charts.invalidate("membership"));
window.addEventListener("resize", () => charts.resize());
window.addEventListener("pagehide", () => life.suspend()); // teardown: the socket closes, the session stays
window.addEventListener("pageshow", (e) => e.persisted && life.resume()); // back from the back/forward cache
boot().catch((e) => notify("error", `The dashboard could not start: ${errorText(e)}`, { timeout: 0 }));
