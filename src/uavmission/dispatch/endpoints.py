"""Endpoints (MAVSDK connection URLs) and matching drone files to them.

``--ports 14540-14547`` listens on ``udpin://127.0.0.1:P`` for each port
(PX4 SITL instance i, and our ArduPilot launcher, send to 14540 + i on
localhost). ``--connect URL`` takes any URL MAVSDK understands. Matching:
an explicit map first (``drone-01=URL``, or a file of such lines or a JSON
object); the remaining drones go to the remaining endpoints in the order
given, but only when the counts agree, so nothing is guessed.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from .errors import EndpointError, MatchError

SCHEMES = ("udp", "udpin", "udpout", "tcp", "tcpin", "tcpout", "serial")
_PORTS = re.compile(r"^(\d+)(?:-(\d+))?$")
DEFAULT_HOST = "127.0.0.1"


def parse_ports(spec: str) -> list[int]:
    """``14540-14547`` or ``14540`` or ``14540,14542`` -> ports."""
    out: list[int] = []
    for part in spec.split(","):
        m = _PORTS.match(part.strip())
        if not m:
            raise EndpointError(f"--ports {spec!r}: expected A-B, e.g. 14540-14547")
        a, b = int(m[1]), int(m[2] or m[1])
        if not 1 <= a <= b <= 65535:
            raise EndpointError(f"--ports {spec!r}: expected 1 <= A <= B <= 65535")
        out.extend(range(a, b + 1))
    return out


def port_url(port: int, host: str = DEFAULT_HOST) -> str:
    return f"udpin://{host}:{port}"


def check_url(url: str) -> str:
    scheme = url.split("://", 1)[0] if "://" in url else ""
    if scheme not in SCHEMES:
        raise EndpointError(f"{url!r}: expected a MAVSDK URL ({', '.join(s + '://' for s in SCHEMES)})")
    return url


def key(url: str) -> str:
    """What identifies an endpoint: ``udp:PORT`` for any UDP listener, else the URL."""
    m = re.match(r"^(udp|udpin)://[^:/]*:(\d+)$", url)
    return f"udp:{m[2]}" if m else url


def parse_map(values: list[str]) -> dict[str, str]:
    """``drone-01=URL`` values, or paths of files holding them (lines, or a JSON object)."""
    out: dict[str, str] = {}
    for v in values:
        pairs: list[tuple[str, str]]
        if "=" in v and not Path(v).is_file():
            name, url = v.split("=", 1)
            pairs = [(name, url)]
        else:
            path = Path(v)
            try:
                text = path.read_text(encoding="utf-8")
            except OSError as exc:
                raise EndpointError(f"--map {v}: not NAME=URL and not a readable file ({exc.strerror})") from None
            if text.lstrip().startswith("{"):
                pairs = [(str(a), str(b)) for a, b in json.loads(text).items()]
            else:
                lines = [ln.split("#", 1)[0].strip() for ln in text.splitlines()]
                pairs = [tuple(ln.split("=", 1)) for ln in lines if ln]  # type: ignore[misc]
        for name, url in pairs:
            name, url = name.strip(), check_url(url.strip())
            if name in out and out[name] != url:
                raise MatchError(f"--map: {name} is mapped to both {out[name]} and {url}")
            out[name] = url
    return out


def match(drones: list[str], endpoints: list[str], explicit: dict[str, str]) -> list[tuple[str, str]]:
    """Pairs (drone name, endpoint URL), in drone order; :class:`MatchError` if ambiguous."""
    unknown = sorted(set(explicit) - set(drones))
    if unknown:
        raise MatchError(f"--map names {', '.join(unknown)}, not among the drone files ({', '.join(drones)})")
    seen: dict[str, str] = {}
    for url in endpoints:
        if key(url) in seen:
            raise MatchError(f"endpoint {url} given twice (also as {seen[key(url)]})")
        seen[key(url)] = url
    taken: dict[str, str] = {}
    for name, url in explicit.items():
        if key(url) in taken:
            raise MatchError(f"--map: {taken[key(url)]} and {name} both mapped to {url}")
        taken[key(url)] = name
    rest_drones = [d for d in drones if d not in explicit]
    rest_eps = [u for u in endpoints if key(u) not in taken]
    if rest_drones and len(rest_drones) != len(rest_eps):
        raise MatchError(
            f"{len(rest_drones)} drone files ({', '.join(rest_drones)}) for {len(rest_eps)} endpoints: "
            "give as many endpoints as drones, or say which goes where with --map drone-01=URL"
        )
    if not rest_drones and rest_eps and not explicit:
        raise MatchError("no drone files to upload")
    by_order = dict(zip(rest_drones, rest_eps, strict=True))
    return [(d, explicit.get(d) or by_order[d]) for d in drones]
