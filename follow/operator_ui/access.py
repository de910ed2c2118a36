"""Who may use the operator page: the token, the Host and Origin checks, and the one
operator who holds control.

Pure and synchronous, so that each rule is tested on its own; ``follow.operator_ui.server``
applies them to every request.
"""

from __future__ import annotations

import hmac
import logging
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import urlsplit

from follow.config.ui import is_loopback_host

__all__ = [
    "MIN_TOKEN_CHARS",
    "AccessPolicy",
    "ControlLease",
    "OperatorUiError",
    "host_name",
    "read_token_file",
]

_log = logging.getLogger(__name__)

MIN_TOKEN_CHARS = 16


class OperatorUiError(Exception):
    """The operator page cannot start (a bad token file, a port in use)."""


def read_token_file(path: Path) -> str:
    """The token in ``path`` (surrounding whitespace dropped); ``OperatorUiError`` naming
    ``ui.token_file`` when it cannot be read or is too short."""
    try:
        token = path.read_text(encoding="utf-8").strip()
    except (OSError, UnicodeDecodeError) as exc:
        raise OperatorUiError(f"ui.token_file: cannot read {path}: {exc}") from exc
    if len(token) < MIN_TOKEN_CHARS:
        raise OperatorUiError(
            f"ui.token_file: {path} holds {len(token)} characters; a token needs at least "
            f"{MIN_TOKEN_CHARS} (make one with `python3 -c 'import secrets; "
            f"print(secrets.token_urlsafe(24))' > {path}`)"
        )
    if any(c.isspace() for c in token):
        raise OperatorUiError(f"ui.token_file: the token in {path} must not contain spaces")
    return token


def host_name(host_header: str) -> str:
    """The name part of a Host header (``[::1]:8080`` -> ``::1``, ``a:80`` -> ``a``)."""
    host = host_header.strip().lower()
    if host.startswith("["):
        end = host.find("]")
        return host[1:end] if end > 0 else host
    return host.rsplit(":", 1)[0] if host.count(":") == 1 else host


@dataclass(frozen=True)
class AccessPolicy:
    """The page's rules for one bind address; each check returns None or the reason."""

    bind_host: str
    token: str | None = None
    allowed_hosts: tuple[str, ...] = ()

    @property
    def token_required(self) -> bool:
        """Whether every request must carry the token."""
        return self.token is not None

    def check_host(self, host_header: str | None) -> str | None:
        """Refuse a Host the page does not answer to (a DNS-rebinding page's name).

        On a wildcard bind (0.0.0.0, ::) with a token and no ``allowed_hosts``, any name
        is accepted: the token guards the page.
        """
        if not host_header:
            return "request has no Host header"
        name = host_name(host_header)
        allowed = {h.lower() for h in self.allowed_hosts} | {self.bind_host.lower()}
        if is_loopback_host(self.bind_host):
            allowed |= {"localhost", "127.0.0.1", "::1"}
        wildcard = self.bind_host in ("0.0.0.0", "::")
        if name in allowed or (wildcard and self.token_required and not self.allowed_hosts):
            return None
        return f"host {name!r} is not served here (ui.allowed_hosts)"

    def check_origin(
        self, origin: str | None, host_header: str | None, fetch_site: str | None
    ) -> str | None:
        """Refuse a request made by another site's page (no CORS: same origin only)."""
        if fetch_site is not None and fetch_site not in ("same-origin", "none"):
            return f"cross-origin request refused (Sec-Fetch-Site: {fetch_site})"
        if origin is None:
            return None  # not sent by a browser's cross-site request
        parts = urlsplit(origin)
        if parts.scheme not in ("http", "https") or not host_header:
            return f"cross-origin request refused (Origin: {origin})"
        if parts.netloc.lower() != host_header.strip().lower():
            return f"cross-origin request refused (Origin: {origin})"
        return None

    def check_token(self, presented: str | None) -> str | None:
        """Refuse a missing or wrong token (compared in constant time)."""
        if self.token is None:
            return None
        if not presented:
            return "a token is required: open the page once as /?token=<token>"
        if not hmac.compare_digest(presented.encode(), self.token.encode()):
            return "wrong token"
        return None


class ControlLease:
    """One operator session holds control; everyone else sees the page read-only.

    The first session that opens the page (or acts) while control is free takes it. The
    holder keeps it while a page of theirs is open, and for ``idle_s`` after their last
    request when none is; then, or when they hand it back, control is free again.
    """

    def __init__(self, idle_s: float, clock: Callable[[], float] = time.monotonic) -> None:
        self.idle_s = idle_s
        self._clock = clock
        self._holder: str | None = None
        self._last_seen_s = 0.0
        self._sockets: dict[str, int] = {}

    @property
    def holder(self) -> str | None:
        """The session that holds control now (None when free)."""
        self._expire()
        return self._holder

    def holds(self, session: str | None) -> bool:
        """Whether ``session`` holds control (and so may command)."""
        return session is not None and self.holder == session

    def take(self, session: str | None) -> bool:
        """Take control if free (or already held); True when ``session`` holds it."""
        if session is None:
            return False
        holder = self.holder
        if holder is None:
            self._holder = session
            _log.info("operator page: session %s took control", session[:8])
        if self._holder == session:
            self._last_seen_s = self._clock()
            return True
        return False

    def release(self, session: str | None) -> bool:
        """Hand control back; True if ``session`` held it."""
        if session is None or self._holder != session:
            return False
        self._holder = None
        _log.info("operator page: session %s handed control back", session[:8])
        return True

    def touch(self, session: str | None) -> None:
        """Note activity of ``session`` (keeps its control alive)."""
        if session is not None and session == self._holder:
            self._last_seen_s = self._clock()

    def page_opened(self, session: str) -> bool:
        """A page of ``session`` connected; it takes control if free. True if it holds it."""
        self._sockets[session] = self._sockets.get(session, 0) + 1
        return self.take(session)

    def page_closed(self, session: str) -> None:
        """A page of ``session`` went away; its last page going frees control."""
        left = self._sockets.get(session, 0) - 1
        if left > 0:
            self._sockets[session] = left
            return
        self._sockets.pop(session, None)
        if self._holder == session:
            self._holder = None
            _log.info("operator page: session %s closed its page; control is free", session[:8])

    def sessions(self) -> Iterable[str]:
        """Sessions with a page open."""
        return tuple(self._sockets)

    def _expire(self) -> None:
        holder = self._holder
        if holder is None or self._sockets.get(holder, 0) > 0:
            return
        if self._clock() - self._last_seen_s > self.idle_s:
            self._holder = None
            _log.info("operator page: session %s idle; control is free", holder[:8])
