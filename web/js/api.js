// REST client for /api (docs/protocol.md §4). Every failure becomes an ApiError with the server's
// {code, field, message, allowed}; a network failure gets code "network".

export class ApiError extends Error {
  constructor({ code, field = null, message, allowed = null }, status = 0) {
    super(message || code);
    this.code = code;
    this.field = field;
    this.allowed = allowed;
    this.status = status;
  }
}

const tuneJob = (id) => `/tune/jobs/${encodeURIComponent(id)}`;
const asking = (sid) => `session=${encodeURIComponent(sid)}`;

/** Create the client; `token` (from the page URL) is passed as a bearer token when present. */
export function createApi(token = null) {
  async function request(method, path, body, { raw = false } = {}) {
    const headers = {};
    if (token) headers.Authorization = `Bearer ${token}`;
    let payload;
    if (body !== undefined) {
      if (typeof body === "string" || body instanceof Blob) {
        payload = body;
        headers["Content-Type"] = "application/json";
      } else {
        payload = JSON.stringify(body);
        headers["Content-Type"] = "application/json";
      }
    }
    let res;
    try {
      res = await fetch(`/api${path}`, { method, headers, body: payload, cache: "no-store" });
    } catch (e) {
      throw new ApiError({ code: "network", message: `the server cannot be reached (${e.message})` });
    }
    if (!res.ok) {
      let info;
      try {
        info = await res.json();
      } catch {
        info = { code: `http_${res.status}`, message: `${method} ${path} failed: HTTP ${res.status}` };
      }
      if (info && info.detail && !info.code) info = { code: `http_${res.status}`, message: JSON.stringify(info.detail) };
      throw new ApiError(info, res.status);
    }
    if (raw) return res;
    if (res.status === 204) return null;
    return res.json();
  }
  return {
    health: () => request("GET", "/health"),
    presets: () => request("GET", "/presets"),
    preset: (name) => request("GET", `/presets/${encodeURIComponent(name)}`),
    schema: () => request("GET", "/schema"),
    createSession: (body) => request("POST", "/sessions", body),
    session: (sid) => request("GET", `/sessions/${sid}`),
    deleteSession: (sid) => request("DELETE", `/sessions/${sid}`),
    watchLink: (sid) => request("GET", `/sessions/${sid}/watch-link`),
    patchParam: (sid, body) => request("PATCH", `/sessions/${sid}/params`, body),
    transport: (sid, body) => request("POST", `/sessions/${sid}/transport`, body),
    view: (sid, body) => request("POST", `/sessions/${sid}/view`, body),
    addLane: (sid, body) => request("POST", `/sessions/${sid}/lanes`, body),
    patchLane: (sid, j, body) => request("PATCH", `/sessions/${sid}/lanes/${j}`, body),
    removeLane: (sid, j) => request("DELETE", `/sessions/${sid}/lanes/${j}`),
    exportJson: (sid) => request("GET", `/sessions/${sid}/export.json`, undefined, { raw: true }),
    exportCsv: (sid) => request("GET", `/sessions/${sid}/export.csv`, undefined, { raw: true }),
    exportMcap: (sid) => request("GET", `/sessions/${sid}/export.mcap`, undefined, { raw: true }),
    importRun: (text) => request("POST", "/runs/import", text),
    runs: () => request("GET", "/runs"),
    // A call whose body names a session names it in the query too, so a proxy routes it (docs/deploy.md §2).
    saveRun: (sid, name) => request("POST", `/runs?${asking(sid)}`, { session: sid, name }),
    run: (id) => request("GET", `/runs/${encodeURIComponent(id)}`),
    loadRun: (id) => request("POST", `/runs/${encodeURIComponent(id)}/load`),
    deleteRun: (id) => request("DELETE", `/runs/${encodeURIComponent(id)}`),
    tuneOptions: () => request("GET", "/tune/options"),
    startTune: (body) => request("POST", body.session ? `/tune/jobs?${asking(body.session)}` : "/tune/jobs", body),
    // A tuning job is its session's (protocol.md §4.4): every call names the asking session `sid`.
    tuneRows: (id, since, sid) => request("GET", `${tuneJob(id)}/rows?since=${since}&${asking(sid)}`),
    cancelTune: (id, sid) => request("POST", `${tuneJob(id)}/cancel?${asking(sid)}`),
    tuneResult: (id, ext, sid) => request("GET", `${tuneJob(id)}/result.${ext}?${asking(sid)}`, undefined, { raw: true }),
    openTuneResult: (text, sid) => request("POST", `/tune/results?${asking(sid)}`, text),
    openTuneRow: (id, index, sid) => request("POST", `${tuneJob(id)}/rows/${index}/open?${asking(sid)}`, { session: sid }),
    tuneImportance: (id, metric, sid) => request("GET", `${tuneJob(id)}/importance?metric=${encodeURIComponent(metric)}&${asking(sid)}`),
    lessons: () => request("GET", "/lessons"),
    dynamics: (sid) => request("GET", `/sessions/${sid}/dynamics`),
  };
}
