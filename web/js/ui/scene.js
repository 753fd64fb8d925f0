// The embedded viser scene: iframe to /viewer/{sid}/ (same origin, proxied websocket), its camera, its
// quietened GUI, and an adaptive render scale: software WebGL shares the CPU with everything else, so
// when the scene's frame rate drops the iframe renders fewer pixels and is scaled up by CSS.

const $ = (id) => document.getElementById(id);
export const SCALES = [1, 1.25, 1.5, 2, 2.5];
const LOW_FPS = 18;
const HIGH_FPS = 40;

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

export function createSceneView() {
  const f = $("scene");
  const wrap = f.parentElement;
  const quality = $("scene-quality");
  let scale = 1;
  let timer = null;

  function apply(s) {
    scale = s;
    document.body.dataset.sceneScale = String(s);
    wrap.style.setProperty("--scene-scale", String(s));
    quality.title = `3D render scale: ${Math.round(100 / s)} % of the pixels per axis`;
  }

  /** Count the iframe's animation frames for 1.5 s, every 3 s, and adapt (quality "auto" only). */
  function monitor() {
    clearTimeout(timer);
    const again = () => (timer = setTimeout(probe, 3000));
    const probe = () => {
      if (quality.value !== "auto") return again();
      const w = f.contentWindow;
      if (!w || document.hidden) return again();
      let n = 0;
      const t0 = performance.now();
      const tick = () => {
        n += 1;
        if (performance.now() - t0 < 1500) w.requestAnimationFrame(tick);
        else {
          apply(nextScale(scale, (n * 1000) / (performance.now() - t0)));
          again();
        }
      };
      w.requestAnimationFrame(tick);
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
      // The scene is watch-only and its controls live in the page: hide viser's own panel and notices.
      st.textContent = ".mantine-Notifications-root{display:none!important} canvas ~ .mantine-Paper-root, .mantine-Paper-root:has(.mantine-ScrollArea-root){display:none!important}";
      d.head.append(st);
    } catch {
      /* not same-origin: leave viser's panel visible */
    }
  }

  /** Point the iframe at a session's viser client with an initial camera. */
  function show(sid, camera) {
    const ws = `${location.origin.replace(/^http/, "ws")}/viser-ws/${sid}`;
    const cam = camera ? `&initialCameraPosition=${camera.position.join(",")}&initialCameraLookAt=${camera.lookAt.join(",")}` : "";
    if (f.dataset.sid === sid) return;
    f.dataset.sid = sid;
    $("scene-msg").hidden = false;
    $("scene-msg").textContent = "connecting to the 3D scene…";
    f.onload = () => {
      $("scene-msg").hidden = true;
      quiet();
      monitor();
    };
    f.src = `/viewer/${sid}/?websocket=${encodeURIComponent(ws)}&hideViserLogo${cam}`;
  }

  /**
   * The viser client is heavy to start and shares this page's main thread: load it once the charts have
   * drawn their first frame (or after 1 s when the run has no samples yet), so opening the page stays quick.
   */
  let latest = null;
  function showSoon(sid, camera, afterFirstDraw) {
    latest = sid;
    let done = false;
    const go = () => {
      if (!done && latest === sid) show(sid, camera);
      done = true;
    };
    afterFirstDraw(go);
    setTimeout(go, 1000);
  }

  apply(1);
  return { show, showSoon, get scale() { return scale; } };
}
