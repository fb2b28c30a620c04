"""A tab of the tuning page over plain HTTP: the requests the browser makes, without a browser.

:class:`PageClient` loads the page as Dash's renderer does (the layout, the callbacks'
declarations, the controls of the package), keeps every component's properties, and
posts a callback request to ``/_dash-update-component`` built from them, with the
pattern-matching inputs expanded over the components on the page; the answer updates
the properties, so the next request carries what the page would show. The load
benchmark (``benchmarks/bench_page_load.py``) and the tests drive the page with it;
:meth:`PageClient.post` also sends a request as given, to post what the page never would.

Only the standard library: a cookie jar per client, so the token of the URL
(:mod:`ehsfmu.app.access`) is sent as the page's own requests send it.
"""
from __future__ import annotations

import http.cookiejar
import json
import time
import urllib.error
import urllib.parse
import urllib.request

__all__ = ["PageClient", "CallbackAnswer", "text_of"]

#: The callback a change of a control, the step, the stop time or the overlays triggers.
REDRAW = "graph.figure"


def _stringify(identity) -> str:
    """A component id as Dash writes it in a callback's names (sorted keys, no spaces)."""
    if isinstance(identity, dict):
        return "{" + ",".join(f"{json.dumps(k)}:{json.dumps(identity[k])}" for k in sorted(identity)) + "}"
    return identity


def _walk(node):
    """Every component of a layout (a tree of ``{"type", "namespace", "props": {"children": ...}}``)."""
    if isinstance(node, list):
        for item in node:
            yield from _walk(item)
    elif isinstance(node, dict) and "props" in node:
        yield node
        yield from _walk(node["props"].get("children"))


def text_of(children) -> str:
    """The text a component's children show (nested components' text joined by spaces)."""
    if children is None:
        return ""
    if isinstance(children, (str, int, float)):
        return str(children)
    if isinstance(children, list):
        return " ".join(part for part in (text_of(c) for c in children) if part)
    if isinstance(children, dict):
        return text_of(children.get("props", {}).get("children"))
    return ""


def _pattern(identity):
    """A callback's id as declared: a dict with wildcards (``["ALL"]``) for a pattern, else the plain id."""
    if isinstance(identity, str) and identity.startswith("{"):
        return json.loads(identity)
    return identity


def _matches(pattern, identity) -> bool:
    if not isinstance(pattern, dict):
        return pattern == identity
    if not isinstance(identity, dict) or set(identity) != set(pattern):
        return False
    return all(isinstance(v, list) or identity[k] == v for k, v in pattern.items())


class CallbackAnswer:
    """The answer to one callback request: the HTTP status, the properties it set, the time it took."""

    def __init__(self, status: int, body: str, seconds: float):
        self.status, self.body, self.seconds = status, body, seconds
        self.response = {}
        if status == 200 and body:
            answer = json.loads(body)
            # the outputs, and what the callback set beyond them (set_props: "sideUpdate")
            for part in ("response", "sideUpdate"):
                for key, props in answer.get(part, {}).items():
                    self.response.setdefault(key, {}).update(props)

    def prop(self, component_id, prop: str, default=None):
        return self.response.get(_stringify(component_id), {}).get(prop, default)

    def text(self, component_id) -> str:
        """The text of ``component_id``'s children as the answer sets them ("" if it does not)."""
        return text_of(self.prop(component_id, "children"))


class PageClient:
    """One tab of the page at ``url`` (the URL ``ehsfmu app`` prints, with its ``?token=...`` if any).

    Parameters
    ----------
    url : str
        The page's URL.
    timeout : float
        Seconds an answer may take before :class:`TimeoutError` (urllib's).
    """

    def __init__(self, url: str, timeout: float = 120.0):
        parts = urllib.parse.urlsplit(url)
        self.base = f"{parts.scheme}://{parts.netloc}"
        self.url = url
        self.timeout = timeout
        self.cookies = http.cookiejar.CookieJar()
        self.opener = urllib.request.build_opener(urllib.request.HTTPCookieProcessor(self.cookies))
        self.components: dict[str, dict] = {}   # stringified id -> props (the page's state as the tab has it)
        self.ids: dict[str, object] = {}        # stringified id -> id
        self.callbacks: list[dict] = []

    # ---- HTTP ------------------------------------------------------------------------------

    def get(self, path: str) -> tuple[int, str]:
        """``(status, text)`` of a GET of ``path`` (or of the full URL given)."""
        return self._request(urllib.request.Request(path if "://" in path else self.base + path))

    def post(self, body, path: str = "/_dash-update-component") -> CallbackAnswer:
        """POST ``body`` (a dict as JSON, or text as it is) to the callbacks; the answer as it comes."""
        data = body.encode() if isinstance(body, str) else json.dumps(body, allow_nan=True).encode()
        request = urllib.request.Request(self.base + path, data=data, method="POST",
                                         headers={"Content-Type": "application/json"})
        started = time.perf_counter()
        status, text = self._request(request)
        return CallbackAnswer(status, text, time.perf_counter() - started)

    def _request(self, request) -> tuple[int, str]:
        try:
            with self.opener.open(request, timeout=self.timeout) as response:
                return response.status, response.read().decode("utf-8", "replace")
        except urllib.error.HTTPError as error:
            return error.code, error.read().decode("utf-8", "replace")

    # ---- the page --------------------------------------------------------------------------

    def open(self) -> "PageClient":
        """Load the page as a browser does: the page (its token becomes a cookie), the layout, the callbacks,
        then the controls of the package shown. Raises ``RuntimeError`` if any of it is refused."""
        for path, what in ((self.url, "the page"), ("/_dash-layout", "the layout"),
                           ("/_dash-dependencies", "the callbacks")):
            status, text = self.get(path)
            if status != 200:
                raise RuntimeError(f"{what}: HTTP {status}: {text.strip()[:200]}")
            if path == "/_dash-layout":
                self._take(json.loads(text))
            elif path == "/_dash-dependencies":
                self.callbacks = json.loads(text)
        answer = self.call("controls.children")
        if answer.status != 200:
            raise RuntimeError(f"the controls: HTTP {answer.status}: {answer.body.strip()[:200]}")
        return self

    def _take(self, layout) -> None:
        for component in _walk(layout):
            identity = component["props"].get("id")
            if identity is not None:
                key = _stringify(identity)
                self.ids[key] = identity
                self.components[key] = component["props"]

    @property
    def session(self) -> str:
        return self.components["session"]["data"]

    def value(self, component_id, prop: str = "value"):
        return self.components[_stringify(component_id)].get(prop)

    def set(self, component_id, value, prop: str = "value") -> None:
        """Change a property as typing into the field does (no request: :meth:`call` sends it)."""
        self.components[_stringify(component_id)][prop] = value

    def keys(self, kind: str) -> list[str]:
        """The parameter names of the controls of ``kind`` on the page (``real``, ``other``, ``refusal``)."""
        return [i["key"] for i in self.ids.values() if isinstance(i, dict) and i.get("type") == kind]

    def _callback(self, output: str) -> dict:
        found = [c for c in self.callbacks if output in c["output"]]
        if not found:
            raise KeyError(f"no callback of the page has the output {output!r}")
        return found[0]

    def _expand(self, declared: dict, with_value: bool):
        pattern = _pattern(declared["id"])
        prop = declared["property"]

        def item(key):
            entry = {"id": self.ids[key], "property": prop}
            if with_value:
                entry["value"] = self.components[key].get(prop) if prop != "id" else self.ids[key]
            return entry

        if isinstance(pattern, dict):
            return [item(key) for key, identity in self.ids.items() if _matches(pattern, identity)]
        return item(pattern) if pattern in self.components else {"id": pattern, "property": prop}

    def body(self, output: str, changed=()) -> dict:
        """The request the page makes for the callback with ``output``, from the properties the tab has.

        ``changed`` is ``[(component_id, prop), ...]``, what triggered it (Dash's ``changedPropIds``).
        """
        callback = self._callback(output)
        names = callback["output"].strip(".").split("...") if callback["output"].startswith("..") else \
            [callback["output"]]
        outputs = []
        for name in names:
            identity, _, prop = name.rpartition(".")
            outputs.append(self._expand({"id": identity, "property": prop.split("@")[0]}, with_value=False))
        return {"output": callback["output"], "outputs": outputs if len(outputs) > 1 else outputs[0],
                "inputs": [self._expand(i, True) for i in callback["inputs"]],
                "state": [self._expand(s, True) for s in callback["state"]],
                "changedPropIds": [f"{_stringify(i)}.{p}" for i, p in changed]}

    def call(self, output: str, changed=(), body: dict | None = None) -> CallbackAnswer:
        """Post the callback with ``output`` (or ``body`` as given) and take its answer into the tab's properties."""
        answer = self.post(body if body is not None else self.body(output, changed))
        for key, props in answer.response.items():
            if key == "controls" and "children" in props:  # another package's controls: the old ones are gone
                for stale in [k for k, identity in self.ids.items() if isinstance(identity, dict)]:
                    del self.ids[stale], self.components[stale]
            if key in self.components:
                self.components[key].update(props)
            for prop, value in props.items():
                if prop == "children":
                    self._take(value)
        return answer

    def redraw(self, **changes) -> CallbackAnswer:
        """Type ``changes`` (``{"controller.eps": "0.02"}``; ``step``, ``stop``: those fields) and redraw."""
        changed = []
        for key, value in changes.items():
            identity = key if key in ("step", "stop") else {"type": "real", "key": key}
            if _stringify(identity) not in self.components:
                identity = {"type": "other", "key": key}
            self.set(identity, value)
            changed.append((identity, "value"))
        return self.call(REDRAW, changed)

    def status(self) -> str:
        """The status line as the tab shows it now."""
        return text_of(self.components["status"].get("children"))
