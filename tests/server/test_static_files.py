"""Only the files the page loads are served (issue 19): the allow-list is derived from index.html and the imports
of its modules; package.json, node_modules and the JS tests answer 404 like a missing file."""

from __future__ import annotations

from pathlib import Path

import pytest

from server.api.static import page_urls, url_file

WEB = Path(__file__).resolve().parents[2] / "web"


def test_page_urls_follow_every_import(tmp_path):
    """src/href of the HTML, then "/…", "./…" and "../…" imports (static, re-exported, dynamic), transitively;
    a module nobody imports and a file the page never names are left out."""
    (tmp_path / "js" / "ui").mkdir(parents=True)
    files = {
        "js/main.js": 'import { a } from "./ui/a.js";\nexport * from "/js/b.js";\nconst c = await import("./c.js");',
        "js/ui/a.js": 'import {\n  x,\n  y,\n} from "../d.js";',
        "js/b.js": "export const b = 1;",
        "js/c.js": 'import "./ui/a.js";',
        "js/d.js": "",
        "js/orphan.js": "",
        "package.json": "{}",
    }
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    html = '<link rel="stylesheet" href="/css/app.css"><script type="module" src="/js/main.js"></script><a href="#x">'
    assert page_urls(tmp_path, [html]) == {
        "/css/app.css",
        "/js/main.js",
        "/js/ui/a.js",
        "/js/b.js",
        "/js/c.js",
        "/js/d.js",
    }
    assert url_file(tmp_path, "/vendor/uplot/uPlot.esm.js") == tmp_path / "node_modules/uplot/dist/uPlot.esm.js"


def test_every_module_of_the_page_is_reached():
    """Every JavaScript module under web/js is one the page loads (none would 404 in the browser)."""
    reached = page_urls(WEB, [(WEB / "index.html").read_text()])
    modules = {"/" + p.relative_to(WEB).as_posix() for p in (WEB / "js").rglob("*.js")}
    assert modules <= reached, sorted(modules - reached)
    assert {"/vendor/uplot/uPlot.esm.js", "/vendor/uplot/uPlot.min.css", "/css/app.css"} <= reached


def test_the_page_files_answer_and_nothing_else(live, http):
    reached = page_urls(WEB, [(WEB / "index.html").read_text()])
    for url in sorted(reached):
        r = http.get(url)
        assert r.status_code == 200 and r.headers["cache-control"] == "no-cache", url
    for url in ("/vendor/swagger-ui/swagger-ui-bundle.js", "/vendor/swagger-ui/swagger-ui.css", "/", "/docs"):
        assert http.get(url).status_code == 200, url
    for path in sorted((WEB / "test").glob("*.js")):  # the JS tests
        assert http.get("/" + path.relative_to(WEB).as_posix()).status_code == 404, path


@pytest.mark.parametrize(
    "url",
    [
        "/package.json",
        "/package-lock.json",
        "/README.md",
        "/node_modules/uplot/package.json",
        "/node_modules/uplot/dist/uPlot.esm.js",
        "/vendor/uplot/package.json",
        "/vendor/swagger-ui/package.json",
        "/test/ring.test.js",
        "/js/../package.json",
        "/js/%2e%2e/package.json",
        "/js/",
        "/index.html",
    ],
)
def test_what_the_page_does_not_load_is_not_found(live, http, url):
    r = http.get(url)
    assert r.status_code == 404 and r.json()["code"] == "not_found", url
    assert r.headers["x-content-type-options"] == "nosniff"
