import json, time
from tests.server.conftest import make_server
from tests.server.helpers import WsClient
from tests.server.util import preset_config, new_session
from websockets.sync.client import connect

def test_dbg(tmp_path_factory):
    srv = make_server(tmp_path_factory, send_queue=8)
    try:
        with srv.client() as http:
            sid = new_session(http, config=preset_config(http, horizon=200.0))["id"]
            slow = connect(f"{srv.ws_base}/ws/{sid}", max_size=None, max_queue=1)
            with WsClient(f"{srv.ws_base}/ws/{sid}") as fast:
                fast.recv(); fast.send(type="speed", speed=10); fast.send(type="play")
                hub = srv.manager.sessions[sid].hub
                for k in range(6):
                    t0, n, nb = time.monotonic(), 0, 0
                    while time.monotonic() - t0 < 1.0:
                        raw = fast.ws.recv(); m = json.loads(raw); n += m["type"] == "frame"; nb += len(raw)
                    print(k, "frames/s", n, "MB/s", nb/1e6, [(len(c.queue), c.dropped, c.needs_resync, c.sent) for c in hub.clients.values()], flush=True)
    finally:
        srv.stop()
