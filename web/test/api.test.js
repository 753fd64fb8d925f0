import { test } from "node:test";
import assert from "node:assert/strict";
import { createApi } from "../js/api.js";

// Every call about a session names it in its URL (path or ?session=), so a proxy in front of several servers
// routes it by the id's tag without reading bodies (docs/deploy.md §2).
function recorder() {
  const urls = [];
  globalThis.fetch = async (url) => {
    urls.push(url);
    return { ok: true, status: 200, json: async () => ({}) };
  };
  return urls;
}

test("calls whose body names a session name it in the query too", async () => {
  const urls = recorder();
  const api = createApi();
  const sid = "w1.AAAAAAAAAAAAAAAAAAAAAA";
  await api.saveRun(sid, "my run");
  await api.startTune({ spec: {}, session: sid });
  await api.openTuneRow("job", 3, sid);
  assert.deepEqual(urls, [
    `/api/runs?session=${sid}`,
    `/api/tune/jobs?session=${sid}`,
    `/api/tune/jobs/job/rows/3/open?session=${sid}`,
  ]);
});

test("a teacher's job (no session) names none", async () => {
  const urls = recorder();
  await createApi().startTune({ spec: {}, session: null });
  assert.deepEqual(urls, ["/api/tune/jobs"]);
});
