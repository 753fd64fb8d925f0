// The embedded viser scene: iframe to /viewer/{sid}/ (same origin, proxied websocket), its camera, its
// quietened GUI, and an adaptive render scale: software WebGL shares the CPU with everything else, so
// when the scene's frame rate drops the iframe renders fewer pixels and is scaled up by CSS.
// Its view controls (camera view, robot look and display scale, layers) send the session's `view` command;
// the server sets the nodes and every viewer's camera (docs/protocol.md §6), so all watchers see the same.

const $ = (id) => document.getElementById(id);
export const SCALES = [1, 1.25, 1.5, 2, 2.5];
const LOW_FPS = 18;
const HIGH_FPS = 40;
// The viewer yields to the page it shares a main thread with: it draws at most VIEW_FPS frames a second, and at
// most YIELD_FPS from when the page's own frames come slower than BEHIND_MS apart until they are twice as fast
// again; while the page processes the server's frames more than LATE_S after they were sent (it trails the run),
// the viewer holds, drawing one frame every HOLD_MS so the view still moves, until the page has caught up (the
// charts and the time readout fell 10-25 s behind the server at 4× on a busy machine, issue 23).
export const VIEW_FPS = 20;
export const YIELD_FPS = 2;
export const BEHIND_MS = 50;
export const LATE_S = 0.2;
export const HOLD_MS = 2000;

/** Whether the viewer yields, for the page's recent frame interval [ms] and whether it yielded so far (pure). */
export function yields(pageFrameMs, yielding) {
  return pageFrameMs > BEHIND_MS || (yielding && pageFrameMs > BEHIND_MS / 2);
}

/** The viewer's least gap between frames [ms]: held while the page trails the run by more than LATE_S [s]
 *  (`late`), else as {@link yields} says (pure). */
export function frameGap(late, yielding) {
  if (late > LATE_S) return HOLD_MS;
  return 1000 / (yielding ? YIELD_FPS : VIEW_FPS);
}

/**
 * How late the page handles the server's frames [s]: the age of the latest frame handled (now − its `wall`)
 * beyond the least age seen, which is the clocks' offset plus the network's delay. While the run is not
 * playing nothing is late. Pure but for the clock passed in.
 */
export function createLateness() {
  let least = Infinity;
  let wall = null;
  return {
    /** A frame stamped `w` (server seconds) was handled at `now` (page seconds). */
    seen(w, now) {
      if (!Number.isFinite(w)) return;
      wall = w;
      least = Math.min(least, now - w);
    },
    /** How late the page is at `now` while the run plays (0 when it does not). */
    late(now, playing) {
      return playing && wall !== null ? Math.max(0, now - wall - least) : 0;
    },
  };
}

// The viewer's messages that only set a node's pose or some of its properties: of several queued for the same node
// (and the same properties), the last one decides what the frame shows.
const SUPERSEDED = new Set(["SetPositionMessage", "SetOrientationMessage", "SceneNodeUpdateMessage"]);

/** What a queued viewer message sets (node and properties), or null when it does more (adds, removes, …). */
function setsKey(m) {
  if (!SUPERSEDED.has(m?.type) || typeof m.name !== "string") return null;
  return m.type === "SceneNodeUpdateMessage" ? `u|${m.name}|${Object.keys(m.updates || {}).sort().join(",")}` : `${m.type}|${m.name}`;
}

/**
 * Drop from viser's message queue (in place) every pose or property message that a later one in the queue sets
 * again for the same node before the next render capture, unless another message also touches that node (an add
 * or a removal keeps its order).
 * Viser applies the whole queue in its next frame: after the viewer held for 2 s at 4× it met about 40 scene
 * updates there, each drawn over by the next. Returns how many were dropped (pure but for the queue).
 */
export function dropSuperseded(queue) {
  if (!Array.isArray(queue) || queue.length < 2) return 0;
  const pinned = new Set(queue.filter((m) => setsKey(m) === null && typeof m?.name === "string").map((m) => m.name));
  const seen = new Set();
  const kept = [];
  for (let i = queue.length - 1; i >= 0; i--) {
    const m = queue[i];
    if (m?.type === "GetRenderRequestMessage") seen.clear(); // a render capture shows the scene as it is there
    const key = setsKey(m);
    if (key !== null && !pinned.has(m.name)) {
      if (seen.has(key)) continue;
      seen.add(key);
    }
    kept.push(m);
  }
  const dropped = queue.length - kept.length;
  if (dropped === 0) return 0;
  queue.length = 0;
  for (let i = kept.length - 1; i >= 0; i--) queue.push(kept[i]);
  return dropped;
}

/**
 * Cap the frame rate of window `w` (the same-origin viewer): its requestAnimationFrame callbacks run no sooner
 * than gap() ms after the last frame it drew, gap() asked again at least every 250 ms while one waits (so a hold
 * ends as soon as the page has caught up). three.js and react-three-fiber look the function up on each frame,
 * so replacing it after load takes effect. Returns the window's own requestAnimationFrame.
 */
function capFrames(w, gap) {
  const raf = w.requestAnimationFrame.bind(w);
  const caf = w.cancelAnimationFrame.bind(w);
  const pending = new Map(); // id → [raf id] or [null, timer]
  let last = -Infinity;
  let seq = 0;
  w.requestAnimationFrame = (cb) => {
    const id = ++seq;
    const frame = () => pending.set(id, [raf((ts) => {
      pending.delete(id);
      last = Math.max(last, ts);
      dropSuperseded(w.__viserMutable?.messageQueue); // what a held frame would apply only to draw over it
      cb(ts);
    })]);
    const due = () => {
      const wait = last + gap() - 2 - w.performance.now(); // 2 ms: a frame due at the next vsync is not pushed one further
      if (wait > 1) pending.set(id, [null, w.setTimeout(due, Math.min(wait, 250))]);
      else frame();
    };
    due();
    return id;
  };
  w.cancelAnimationFrame = (id) => {
    const p = pending.get(id);
    pending.delete(id);
    if (p?.[0] !== undefined && p[0] !== null) caf(p[0]);
    else if (p) w.clearTimeout(p[1]);
  };
  return raf;
}

/** The page's frame interval, smoothed over a few frames [ms]; measured while `on()` holds. */
function pageFrames(on) {
  let ms = 1000 / 60;
  let last = null;
  const tick = (ts) => {
    if (last !== null) ms += (Math.min(ts - last, 1000) - ms) * 0.2;
    last = ts;
    if (on()) requestAnimationFrame(tick);
    else last = null;
  };
  return { start: () => last === null && requestAnimationFrame(tick), get ms() { return ms; } };
}

/**
 * Next render scale for a measured frame rate (pure; exported for the tests). Rendering cost goes with the
 * pixel count, i.e. 1/scale², so a slow scene jumps straight to the scale that should reach LOW_FPS.
 */
export function nextScale(scale, fps) {
  const k = SCALES.indexOf(scale);
  if (fps < LOW_FPS && k < SCALES.length - 1) {
    const want = scale * Math.sqrt(LOW_FPS / Math.max(fps, 1));
    return SCALES.find((s) => s >= want - 1e-9) ?? SCALES[SCALES.length - 1];
  }
  if (fps > HIGH_FPS && k > 0) return SCALES[k - 1];
  return scale;
}

/** Camera views: value sent as `camera` (follow: `follow:j` → camera "follow", follow_lane j). */
const VIEWS = [
  ["fit", "fit path + plan", "Reference path, re-plans and robots in view (oblique)"],
  ["plan", "plan close-up", "The re-planned Bezier entries and the robots (falls back to fit without a plan)"],
  ["top", "top down", "The path from straight above"],
];
const LOOKS = [
  ["translucent", "translucent"],
  ["outline", "outline"],
  ["solid", "solid"],
];
const SIZES = [
  ["auto", "auto"],
  ["1", "true size"],
  ["0.5", "½"],
  ["0.25", "¼"],
  ["0.1", "⅒"],
];
const LAYERS = [
  ["show_trail", "trail", "Each robot's recent trail"],
  ["show_reference", "reference", "The reference path Pd"],
  ["show_plan", "plan", "Re-planned Bezier entry, its control polygon and the mapping point"],
  ["show_error", "error", "Error vector from the robot to its (magnified) reference point"],
];

function el(tag, props = {}, ...kids) {
  const e = Object.assign(document.createElement(tag), props);
  e.append(...kids);
  return e;
}

function select(id, label, title, options) {
  const s = el("select", { id, title });
  s.setAttribute("aria-label", label);
  for (const [value, text, tip] of options) s.append(el("option", { value, textContent: text, title: tip ?? "" }));
  return s;
}

/**
 * The view controls above the scene.
 * @param {{send:(type:string, fields?:object)=>any, canControl:()=>boolean, lanes:()=>object[]}} io
 */
function createViewControls(io) {
  const view = select("scene-view", "Camera view", "Camera of the 3D scene (for every viewer of the session)", VIEWS);
  const look = select("scene-robot", "Robot display", "Robot body: translucent, outline only, or solid", LOOKS);
  const size = select("scene-robot-scale", "Robot display scale", "Robot display scale (auto: small beside the path; true size = 1)", SIZES);
  const boxes = LAYERS.map(([key, text, title]) => {
    const b = el("input", { type: "checkbox", checked: true, id: `scene-${key}` });
    b.dataset.key = key;
    return [b, el("label", { className: "inline", title }, b, text)];
  });
  const bar = el(
    "div",
    { className: "scene-tools", id: "scene-tools" },
    el("label", { className: "inline" }, "view ", view),
    el("label", { className: "inline" }, "robot ", look),
    el("label", { className: "inline" }, "size ", size),
    el("span", { className: "scene-layers", title: "Layers" }, ...boxes.map(([, l]) => l)),
  );
  // The one gesture in the scene (server/scene_kick.py): shown to those whose drag the proxy passes on.
  const kickHint = el("span", {
    className: "hint scene-kick-hint", id: "scene-kick-hint", hidden: true,
    textContent: "drag a robot to kick",
    title: "Drag from a robot in the 3D view to kick every lane (Shift-drag: that lane only). The drag's direction is the kick's direction, its length on the ground its size (10 N·s per metre, at most the Disturb panel's bound). Recorded in the run like a panel kick.",
  });
  bar.append(kickHint);
  // A narrow card (125 % zoom) folds the controls behind one button that names the view (web/css/scene.css),
  // so the 3D view keeps its height; wider, the button is not shown and the controls always are.
  const fold = el("button", { type: "button", className: "scene-tools-fold", id: "scene-tools-fold", title: "Show or hide the view controls" });
  fold.setAttribute("aria-controls", "scene-tools");
  const summarise = () => {
    const open = bar.classList.contains("open");
    fold.setAttribute("aria-expanded", String(open));
    fold.textContent = `${view.selectedOptions[0]?.textContent ?? view.value} · ${look.value} ${open ? "▴" : "▾"}`;
  };
  fold.addEventListener("click", () => {
    bar.classList.toggle("open");
    summarise();
  });
  bar.prepend(fold);
  const send = (fields) => io.send("view", fields);
  view.addEventListener("change", () => {
    const [camera, lane] = view.value.split(":");
    send(lane === undefined ? { camera } : { camera, follow_lane: +lane });
  });
  look.addEventListener("change", () => send({ robot: look.value }));
  size.addEventListener("change", () => send({ robot_scale: size.value === "auto" ? "auto" : +size.value }));
  for (const [b] of boxes) b.addEventListener("change", () => send({ [b.dataset.key]: b.checked }));

  /** Show the session's options (from hello / view events); the follow entries list the lanes by name. */
  function setView(v) {
    const lanes = io.lanes() || [];
    const want = [...VIEWS.map(([value]) => value), ...lanes.map((_, j) => `follow:${j}`), "free"];
    if ([...view.options].map((o) => o.value).join() !== want.join() || lanes.some((l, j) => view.options[VIEWS.length + j].textContent !== `follow ${l.name}`)) {
      view.replaceChildren(...VIEWS.map(([value, text, tip]) => el("option", { value, textContent: text, title: tip })));
      lanes.forEach((l, j) => view.append(el("option", { value: `follow:${j}`, textContent: `follow ${l.name}`, title: `Camera follows ${l.name}` })));
      view.append(el("option", { value: "free", textContent: "free", title: "The server leaves the camera alone (orbit with the mouse)" }));
    }
    if (v.camera) view.value = v.camera === "follow" ? `follow:${v.follow_lane ?? 0}` : v.camera;
    if (v.robot) look.value = v.robot;
    if (v.robot_scale !== undefined) {
      size.value = String(v.robot_scale);
      if (size.value !== String(v.robot_scale)) size.value = "auto";
      size.options[0].textContent = v.robot_scale_shown ? `auto (${(+v.robot_scale_shown).toFixed(2)})` : "auto";
    }
    for (const [b] of boxes) if (typeof v[b.dataset.key] === "boolean") b.checked = v[b.dataset.key];
    summarise();
    const ctl = io.canControl();
    for (const c of [view, look, size, ...boxes.map(([b]) => b)]) c.disabled = !ctl;
    kickHint.hidden = !ctl;
  }
  return { bar, setView };
}

const NO_SCENE_CMD = "omr-dashboard --no-scene";
/** What the scene card says on a server started with `omr-dashboard --no-scene`. */
export const NO_SCENE = `No 3D scene: this server runs without it (${NO_SCENE_CMD}). The charts show the run.`;

export function createSceneView(io = null) {
  const f = $("scene");
  const wrap = f.parentElement;
  const quality = $("scene-quality");
  let scale = 1;
  let timer = null;
  const frames = pageFrames(() => !!viewer());
  let rawFrame = null; // the viewer's own requestAnimationFrame: the render scale follows what it can draw
  const lateness = createLateness();
  const now = () => (performance.timeOrigin + performance.now()) / 1000;

  function apply(s) {
    scale = s;
    document.body.dataset.sceneScale = String(s);
    wrap.style.setProperty("--scene-scale", String(s));
    quality.title = `3D render scale: ${Math.round(100 / s)} % of the pixels per axis`;
  }

  /** The viewer's window, if the iframe holds it (same origin); null when it failed to load (an error page). */
  function viewer() {
    try {
      const w = f.contentWindow;
      return w && w.location.pathname.startsWith("/viewer/") ? w : null;
    } catch {
      return null;
    }
  }

  /** Count the iframe's animation frames for 1.5 s, every 3 s, and adapt (quality "auto" only). */
  function monitor() {
    clearTimeout(timer);
    const again = () => (timer = setTimeout(probe, 3000));
    const probe = () => {
      if (quality.value !== "auto") return again();
      const w = viewer();
      if (!w) return; // gone (another session loads, or it failed): onload starts again
      if (document.hidden) return again();
      let n = 0;
      const t0 = performance.now();
      const tick = () => {
        n += 1;
        if (performance.now() - t0 < 1500) rawFrame(tick);
        else {
          apply(nextScale(scale, (n * 1000) / (performance.now() - t0)));
          again();
        }
      };
      rawFrame(tick);
    };
    timer = setTimeout(probe, 1500);
  }

  quality.addEventListener("change", () => {
    if (quality.value !== "auto") apply(+quality.value);
  });

  function quiet() {
    try {
      const d = f.contentDocument;
      if (!d || d.getElementById("omr-quiet")) return;
      const st = d.createElement("style");
      st.id = "omr-quiet";
      // The scene has no viser GUI (its controls live in the page; a drag on a robot kicks): hide viser's panel and notices.
      st.textContent = ".mantine-Notifications-root{display:none!important} canvas ~ .mantine-Paper-root, .mantine-Paper-root:has(.mantine-ScrollArea-root){display:none!important}";
      d.head.append(st);
    } catch {
      /* not same-origin: leave viser's panel visible */
    }
  }

  /** Point the iframe at a session's viser client (its first camera is the server's view, docs/protocol.md §6). */
  function show(sid) {
    // the dashboard socket's credential: the proxy passes a watcher's camera only (docs/protocol.md §6)
    const token = io?.token ? `?token=${encodeURIComponent(io.token)}` : "";
    const ws = `${location.origin.replace(/^http/, "ws")}/viser-ws/${sid}${token}`;
    if (f.dataset.sid === sid) return;
    f.dataset.sid = sid;
    $("scene-msg").hidden = false;
    $("scene-msg").textContent = "connecting to the 3D scene…";
    f.onload = () => {
      const w = viewer();
      if (!w) {
        clearTimeout(timer);
        Object.assign($("scene-msg"), { hidden: false, textContent: "The 3D scene could not be loaded (the charts work without it): reload the page to try again." });
        return;
      }
      $("scene-msg").hidden = true;
      quiet();
      let yielding = false;
      rawFrame = capFrames(w, () => frameGap(lateness.late(now(), !!io?.playing()), (yielding = yields(frames.ms, yielding))));
      frames.start();
      monitor();
    };
    // viser's ?darkMode: its canvas and panels dark like the page (it stayed white in the dark theme)
    const dark = window.matchMedia?.("(prefers-color-scheme: dark)").matches ? "&darkMode" : "";
    f.src = `/viewer/${sid}/?websocket=${encodeURIComponent(ws)}${dark}`;
  }
  window.matchMedia?.("(prefers-color-scheme: dark)").addEventListener("change", () => {
    const sid = f.dataset.sid;
    if (!sid) return;
    f.dataset.sid = ""; // the viewer reloads in the new scheme
    show(sid);
  });

  /**
   * The viser client is heavy to start and shares this page's main thread: load it once the charts have
   * drawn their first frame (or after 1 s when the run has no samples yet), so opening the page stays quick.
   */
  let latest = null;
  function showSoon(sid, afterFirstDraw) {
    latest = sid;
    let done = false;
    const go = () => {
      if (!done && latest === sid) show(sid);
      done = true;
    };
    afterFirstDraw(go);
    setTimeout(go, 1000);
  }

  /**
   * Let go of the session shown, before it is left (and maybe deleted): a show still waiting for it is dropped and
   * the iframe unloads its viewer, so nothing asks for /viewer/{old}/ or its socket once the session is gone.
   * Resolves when the iframe holds about:blank.
   */
  function detach() {
    latest = null;
    clearTimeout(timer);
    if (!f.dataset.sid) return Promise.resolve();
    delete f.dataset.sid;
    $("scene-msg").hidden = false;
    $("scene-msg").textContent = "connecting to the 3D scene…";
    return new Promise((resolve) => {
      f.onload = null;
      f.addEventListener("load", () => resolve(), { once: true }); // a show() before it loads resolves it too
      f.src = "about:blank";
    });
  }

  const controls = io ? createViewControls(io) : null;
  if (controls) wrap.before(controls.bar);

  let off = false; // after none(): the session's view reports no longer reach the (hidden) view controls
  /** The server runs without the 3D scene (its sessions' `viewer` is null): say so in its place, nothing
   *  loaded, the view controls hidden and the card's header controls disabled with that reason on hover. */
  function none() {
    latest = null;
    off = true;
    const [before, after] = NO_SCENE.split(NO_SCENE_CMD); // the command on one line, as it is typed
    $("scene-msg").replaceChildren(before, el("code", { className: "cmd", textContent: NO_SCENE_CMD }), after);
    $("scene-msg").hidden = false;
    f.hidden = true;
    if (controls) controls.bar.hidden = true;
    for (const c of f.closest(".card").querySelectorAll("input, select, button")) Object.assign(c, { disabled: true, title: NO_SCENE });
  }

  apply(1);
  return {
    show, showSoon, detach, none, setView: (v) => off || controls?.setView(v), get scale() { return scale; },
    /** The page handled a frame of the run stamped `wall` (the server's clock, docs/protocol.md §5.2). */
    seen: (wall) => lateness.seen(wall, now()),
  };
}
