"""Who may use the tuning page: a secret token when it is served beyond this machine.

On a loopback address (127.0.0.1, ::1, localhost) the page needs no token: only this
machine reaches it. A request there whose ``Host`` header names another machine is
refused all the same, so that a web page elsewhere cannot reach the server through a
name it points at 127.0.0.1 (DNS rebinding).

Bound to any other address, the page needs a token: the one given (``--token`` or
``EHSFMU_APP_TOKEN``), else a random one (:func:`secrets.token_urlsafe`) printed in the URL
``http://HOST:PORT/?token=...``. Every request must carry it, in one of three ways:

- the query parameter ``token`` (the printed URL): the answer then sets a cookie with it,
  so the page's own requests (its scripts, its callbacks) carry it from then on;
- that cookie, ``ehsfmu-app-token-PORT`` (one per port: cookies do not tell ports apart);
- the header ``Authorization: token TOKEN`` (scripts).

Anything else is answered 403 with one line saying what is missing. Tokens are compared
with :func:`hmac.compare_digest`, in a time that does not depend on where they differ.
"""
from __future__ import annotations

import hmac
import ipaddress
import os
import secrets
import socket

__all__ = ["TOKEN_VARIABLE", "MIN_TOKEN_LENGTH", "is_loopback", "page_token", "page_url", "cookie_name",
           "install_access_check"]

#: The environment variable that gives the token when ``--token`` does not.
TOKEN_VARIABLE = "EHSFMU_APP_TOKEN"
#: The shortest token accepted: a short token is guessed by trying.
MIN_TOKEN_LENGTH = 16
#: The query parameter that carries the token in the printed URL.
QUERY_PARAMETER = "token"
#: The scheme of the ``Authorization`` header that carries it.
HEADER_SCHEME = "token"


def is_loopback(host: str) -> bool:
    """Whether binding ``host`` serves this machine only: every address it stands for is a loopback one.

    A wildcard (``0.0.0.0``, ``::``, empty) serves every interface; a name is resolved, and
    one that does not resolve counts as beyond loopback (the server then fails to bind it).
    """
    host = host.strip().strip("[]")
    if host.lower() == "localhost" or host.lower().endswith(".localhost"):
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        pass
    if not host:
        return False
    try:
        addresses = {info[4][0] for info in socket.getaddrinfo(host, None)}
    except OSError:
        return False
    return bool(addresses) and all(ipaddress.ip_address(a.split("%")[0]).is_loopback for a in addresses)


def page_token(host: str, given: str | None = None, environ=os.environ) -> str | None:
    """The token the page requires: ``given``, else ``EHSFMU_APP_TOKEN``, else a new one beyond loopback.

    Returns None (no token) only on a loopback address with none given.

    Raises
    ------
    ValueError
        A given token shorter than :data:`MIN_TOKEN_LENGTH` characters, or with characters a
        URL or a cookie cannot carry as they are.
    """
    source = "--token"
    if given is None and environ.get(TOKEN_VARIABLE):
        given, source = environ[TOKEN_VARIABLE], TOKEN_VARIABLE
    if given is not None:
        if len(given) < MIN_TOKEN_LENGTH:
            raise ValueError(f"{source}: a token of {len(given)} characters is too easily guessed: give at least "
                             f"{MIN_TOKEN_LENGTH}, or none to have one generated")
        allowed = set("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-._~")
        if not set(given) <= allowed:
            raise ValueError(f"{source}: a token may hold letters, digits and - . _ ~ only (it travels in a URL "
                             "and a cookie)")
        return given
    return None if is_loopback(host) else secrets.token_urlsafe(24)


def _url_host(host: str) -> str:
    return f"[{host}]" if ":" in host and not host.startswith("[") else host


def page_url(host: str, port: int, token: str | None) -> str:
    """The page's URL as printed: with ``?token=...`` when it needs one.

    A wildcard address is not a place a browser can go: the URL names this machine's
    host name instead.
    """
    shown = host.strip().strip("[]")
    if shown in ("", "0.0.0.0", "::"):
        shown = socket.gethostname()
    query = f"?{QUERY_PARAMETER}={token}" if token else ""
    return f"http://{_url_host(shown)}:{port}/{query}"


def cookie_name(port: int) -> str:
    """The cookie that carries the token after the first request."""
    return f"ehsfmu-app-token-{port}"


def _loopback_name(host_header: str) -> bool:
    """Whether a ``Host`` header names this machine (a loopback address or localhost), whatever its port."""
    name = host_header.strip()
    if name.startswith("["):
        name = name[1:name.find("]")] if "]" in name else name[1:]
    elif name.count(":") == 1:
        name = name.split(":")[0]
    if name.lower() == "localhost" or name.lower().endswith(".localhost"):
        return True
    try:
        return ipaddress.ip_address(name).is_loopback
    except ValueError:
        return False


def install_access_check(server, host: str, port: int, token: str | None) -> None:
    """Refuse, with 403 and one line, every request to the Flask ``server`` that may not use the page.

    With ``token`` None (loopback), a request whose ``Host`` header is not a loopback name;
    with a token, a request that carries no token or another (module docstring).
    """
    from flask import Response, g, request

    cookie = cookie_name(port)
    bound = host.strip().strip("[]").lower()

    def refuse(text: str):
        return Response(f"ehsfmu app: {text}\n", status=403, mimetype="text/plain")

    def check():
        if token is None:
            header = request.host or ""
            if _loopback_name(header) or header.split(":")[0].lower() == bound:
                return None
            return refuse(f"this server answers requests for its loopback address only, not for {header!r}: "
                          f"open http://127.0.0.1:{port}/")
        from_query = request.args.get(QUERY_PARAMETER)
        scheme, _, from_header = request.headers.get("Authorization", "").partition(" ")
        supplied = from_query or request.cookies.get(cookie) or (
            from_header.strip() if scheme.lower() == HEADER_SCHEME else None)
        if not supplied:
            return refuse("this page needs its token: open the URL the server printed (it ends in ?token=...), "
                          "or send the header 'Authorization: token TOKEN'")
        if not hmac.compare_digest(supplied.encode("utf-8", "replace"), token.encode("utf-8")):
            return refuse("wrong token: open the URL the server printed (it ends in ?token=...)")
        g.ehsfmu_token_from_query = from_query is not None and request.cookies.get(cookie) != token
        return None

    def remember(response):
        if g.get("ehsfmu_token_from_query"):
            # Lax: sent with the page's own requests and when following a link to it, never with a
            # request another site's page makes (so that page cannot use the tab's access).
            response.set_cookie(cookie, token, httponly=True, samesite="Lax", path="/")
        return response

    # First in line: nothing else of the server runs for a refused request.
    server.before_request_funcs.setdefault(None, []).insert(0, check)
    server.after_request(remember)
