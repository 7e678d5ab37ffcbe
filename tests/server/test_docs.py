"""The API docs and the dashboard are served whole by the app: a cell cut off from the
internet reads them too."""

from __future__ import annotations

import re
from pathlib import Path

from fastapi.testclient import TestClient

from reprise.server.main import create_app
from tests.conftest import ROOT
from tests.server.conftest import settings_for

OUTSIDE = re.compile(
    r"""(?:src|href)\s*=\s*["']?\s*(?:https?:)?//|url:\s*['"](?:https?:)?//""", re.I
)


def test_the_docs_page_and_its_files_come_from_the_app(client: TestClient) -> None:
    page = client.get("/docs")
    assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
    assert not OUTSIDE.search(page.text), "the docs page refers to another host"
    assert '"validatorUrl": null' in page.text  # no badge fetched from swagger.io
    wanted = re.findall(r"""(?:src|href)="([^"]+)\"""", page.text)
    assert {w.rsplit("/", 1)[1] for w in wanted} == {
        "swagger-ui.css",
        "favicon-32x32.png",
        "swagger-ui-bundle.js",
    }
    kinds = {".css": "text/css", ".png": "image/png", ".js": "text/javascript"}
    for path in wanted:  # every file it loads is there, and is what it says
        got = client.get(path)
        assert got.status_code == 200, path
        assert got.headers["content-type"].startswith(kinds[Path(path).suffix]), path
    assert client.get("/docs/assets/favicon-32x32.png").content.startswith(b"\x89PNG")
    assert "SwaggerUIBundle" in client.get("/docs/assets/swagger-ui-bundle.js").text
    spec = client.get("/openapi.json").json()
    assert spec["openapi"].startswith("3.1") and "servers" not in spec
    assert client.get("/redoc").status_code == 404  # it would load from a CDN
    assert client.get("/docs/assets/nothing.js").status_code == 404


def test_the_docs_and_the_dashboard_need_no_token_where_reads_do(tmp_path: Path) -> None:
    with TestClient(create_app(settings_for(tmp_path, token="s3cret", token_for_reads=True))) as c:
        for data in ("/runs", "/faults", "/rules"):
            assert c.get(data).status_code == 401, data
        for page in ("/docs", "/docs/assets/swagger-ui.css", "/openapi.json", "/", "/ui/app.js"):
            assert c.get(page).status_code == 200, page


def test_the_dashboard_and_its_files_come_from_the_app(client: TestClient) -> None:
    page = client.get("/")
    assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
    policy = page.headers["content-security-policy"]
    assert "default-src 'self'" in policy and "script-src 'self';" in policy
    wanted = re.findall(r'(?:src|href)="(/[^"]+)"', page.text)
    assert set(wanted) == {"/docs", "/ui/app.css", "/ui/app.js"}
    for text in (page.text, client.get("/ui/app.css").text, client.get("/ui/app.js").text):
        assert not OUTSIDE.search(text), "the dashboard refers to another host"
        assert not re.search(r"https?://", text), "the dashboard names another host"
    # app.js and every module it imports, each asked for again at every load (an upgrade
    # mixes no new module with an old one)
    modules, seen = ["app.js"], set()
    while modules:
        name = modules.pop()
        seen.add(name)
        r = client.get(f"/ui/{name}")
        assert r.status_code == 200, name
        assert r.headers["content-type"].startswith("text/javascript"), name
        assert r.headers["cache-control"] == "no-cache", name
        assert not OUTSIDE.search(r.text) and not re.search(r"https?://", r.text), name
        modules += [m for m in re.findall(r'from "\./([\w-]+\.js)"', r.text) if m not in seen]
    on_disk = {p.name for p in (ROOT / "server/dashboard/ui").glob("*.js")}
    assert seen == on_disk  # every module is reached, none is left over
    assert client.get("/ui/app.css").headers["content-type"].startswith("text/css")
    assert client.get("/ui/nothing.js").status_code == 404
    assert client.get("/ui/index.html").status_code == 404  # the page only at /, with its policy
    for path in ("/", "/ui/app.js", "/docs", "/health", "/runs", "/nowhere"):
        answer = client.get(path)  # no page of another site may frame any of them
        assert answer.headers["x-frame-options"] == "DENY", path
        assert "frame-ancestors 'none'" in answer.headers["content-security-policy"], path
    assert client.get("/ui/../server/main.py").status_code == 404


def test_an_internal_error_is_not_framed_either(tmp_path: Path) -> None:
    app = create_app(settings_for(tmp_path))

    @app.get("/boom")
    def boom() -> None:
        raise RuntimeError("a fault of ours")

    with TestClient(app, raise_server_exceptions=False) as c:
        answer = c.get("/boom")
    assert answer.status_code == 500
    assert "internal error (RuntimeError)" in answer.json()["detail"]
    assert answer.headers["x-frame-options"] == "DENY"
    assert answer.headers["content-security-policy"] == "frame-ancestors 'none'"
