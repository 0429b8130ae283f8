"""Endpoints (MAVSDK connection URLs) and matching drone files to them.

``--ports 14540-14547`` listens on ``udpin://127.0.0.1:P`` for each port
(PX4 SITL instance i, and our ArduPilot launcher, send to 14540 + i on
localhost). ``--connect URL`` takes any URL MAVSDK understands. Matching:
an explicit map first (``drone-01=URL``, or a file of such lines or a JSON
object); the remaining drones go to the remaining endpoints in the order
given, but only when the counts agree, so nothing is guessed.

Several vehicles on one link (a radio mesh, SITL instances sending to one
UDP port) are told apart by MAVLink system id: ``URL#sysid=N``. Drones that
share an endpoint must each name a distinct system id.
"""

from __future__ import annotations

import json
import re
from collections import defaultdict
from pathlib import Path

from .errors import EndpointError, MatchError

SCHEMES = ("udp", "udpin", "udpout", "tcp", "tcpin", "tcpout", "serial")
_PORTS = re.compile(r"^(\d+)(?:-(\d+))?$")
DEFAULT_HOST = "127.0.0.1"
_SYSID = re.compile(r"^(.*)#sysid=(\d+)$")
_COMMENT = re.compile(r"(^|\s)#.*$")  # a `#` after a space or at the start; `URL#sysid=N` is no comment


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


def split_sysid(url: str) -> tuple[str, int | None]:
    """``udpin://127.0.0.1:14550#sysid=3`` -> (``udpin://127.0.0.1:14550``, 3); no ``#sysid``: None."""
    m = _SYSID.match(url)
    return (m[1], int(m[2])) if m else (url, None)


def check_url(url: str) -> str:
    base, sysid = split_sysid(url)
    if "#" in base or (sysid is not None and not 1 <= sysid <= 255):
        raise EndpointError(f"{url!r}: expected URL#sysid=N with a system id N in 1..255")
    scheme = base.split("://", 1)[0] if "://" in base else ""
    if scheme not in SCHEMES:
        raise EndpointError(f"{url!r}: expected a MAVSDK URL ({', '.join(s + '://' for s in SCHEMES)})")
    return url


def key(url: str) -> str:
    """What identifies a link: ``udp:PORT`` for any UDP listener, else the URL (without ``#sysid``)."""
    base = split_sysid(url)[0]
    m = re.match(r"^(udp|udpin)://[^:/]*:(\d+)$", base)
    return f"udp:{m[2]}" if m else base


def ident(url: str) -> tuple[str, int | None]:
    """What identifies a vehicle: its link and, if given, its system id."""
    return key(url), split_sysid(url)[1]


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
                lines = [_COMMENT.sub("", ln).strip() for ln in text.splitlines()]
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
    seen: dict[tuple[str, int | None], str] = {}
    for url in endpoints:
        if ident(url) in seen:
            raise MatchError(f"endpoint {url} given twice (also as {seen[ident(url)]})")
        seen[ident(url)] = url
    taken: dict[tuple[str, int | None], str] = {}
    for name, url in explicit.items():
        if ident(url) in taken:
            raise MatchError(f"--map: {taken[ident(url)]} and {name} both mapped to {url}")
        taken[ident(url)] = name
    taken_links = {link for link, _ in taken}  # a link without #sysid is taken by any drone mapped to it
    rest_drones = [d for d in drones if d not in explicit]
    rest_eps = [
        u for u in endpoints if ident(u) not in taken and (ident(u)[1] is not None or key(u) not in taken_links)
    ]
    if rest_drones and len(rest_drones) != len(rest_eps):
        raise MatchError(
            f"{len(rest_drones)} drone files ({', '.join(rest_drones)}) for {len(rest_eps)} endpoints: "
            "give as many endpoints as drones, or say which goes where with --map drone-01=URL"
        )
    if not rest_drones and rest_eps and not explicit:
        raise MatchError("no drone files to upload")
    by_order = dict(zip(rest_drones, rest_eps, strict=True))
    pairs = [(d, explicit.get(d) or by_order[d]) for d in drones]
    check_shared(pairs)
    return pairs


def check_shared(pairs: list[tuple[str, str]]) -> None:
    """Drones sharing a link must each name their own system id, else which vehicle is whose is a guess."""
    by_link: dict[str, list[tuple[str, str]]] = defaultdict(list)
    for d, url in pairs:
        by_link[key(url)].append((d, url))
    for group in by_link.values():
        link = split_sysid(group[0][1])[0]
        if len(group) > 1 and any(split_sysid(url)[1] is None for _, url in group):
            names = " and ".join(d for d, _ in group)
            raise MatchError(f"{names} share {link}: give each its system id (--map {group[0][0]}={link}#sysid=N)")
        by_id: dict[int | None, str] = {}
        for d, url in group:
            sysid = split_sysid(url)[1]
            if sysid in by_id:
                raise MatchError(f"{by_id[sysid]} and {d} both mapped to {link}#sysid={sysid}")
            by_id[sysid] = d
