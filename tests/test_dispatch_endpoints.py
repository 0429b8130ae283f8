"""Endpoints and matching drone files to vehicles."""

from __future__ import annotations

from pathlib import Path

import pytest

from uavmission.dispatch.endpoints import match, parse_map, parse_ports, port_url
from uavmission.dispatch.errors import EndpointError, MatchError

DRONES = ["drone-01", "drone-02", "drone-03"]
EPS = [port_url(p) for p in parse_ports("14540-14542")]


def test_port_range_becomes_loopback_listeners() -> None:
    """--ports 14540-14542 listens on 127.0.0.1, one URL per port, in order."""
    assert EPS == ["udpin://127.0.0.1:14540", "udpin://127.0.0.1:14541", "udpin://127.0.0.1:14542"]
    with pytest.raises(EndpointError, match="A-B"):
        parse_ports("14540..14547")


def test_port_order_when_counts_agree() -> None:
    """Without a map, drone i goes to endpoint i."""
    assert match(DRONES, EPS, {}) == list(zip(DRONES, EPS, strict=True))


def test_explicit_map_wins_and_the_rest_follow_in_order() -> None:
    """drone-01=udp://:14542 takes that port (any spelling of it); the others fill the rest in order."""
    pairs = match(DRONES, EPS, parse_map(["drone-01=udp://:14542"]))
    assert pairs == [("drone-01", "udp://:14542"), ("drone-02", EPS[0]), ("drone-03", EPS[1])]


def test_ambiguous_matches_are_refused() -> None:
    """More endpoints than drones, two drones on one endpoint, an endpoint twice, an unknown drone."""
    with pytest.raises(MatchError, match="--map"):
        match(DRONES[:2], EPS, {})
    with pytest.raises(MatchError, match="both mapped"):
        match(DRONES, EPS, {"drone-01": EPS[0], "drone-02": "udp://:14540"})
    with pytest.raises(MatchError, match="twice"):
        match(DRONES, [EPS[0], EPS[0], EPS[1]], {})
    with pytest.raises(MatchError, match="drone-09"):
        match(DRONES, EPS, {"drone-09": EPS[0]})


def test_map_file(tmp_path: Path) -> None:
    """A map file of NAME=URL lines (comments allowed) or a JSON object."""
    lines = tmp_path / "fleet.map"
    lines.write_text("# bench\ndrone-02 = serial:///dev/ttyUSB0:57600\n", encoding="utf-8")
    js = tmp_path / "fleet.json"
    js.write_text('{"drone-03": "tcpout://127.0.0.1:5760"}', encoding="utf-8")
    assert parse_map([str(lines), str(js)]) == {
        "drone-02": "serial:///dev/ttyUSB0:57600",
        "drone-03": "tcpout://127.0.0.1:5760",
    }
    with pytest.raises(EndpointError, match="MAVSDK URL"):
        parse_map(["drone-01=http://x"])


def test_sysid_on_a_shared_endpoint(tmp_path: Path) -> None:
    """URL#sysid=N in --map and map files (a trailing comment is no sysid); one (link, sysid) per drone."""
    shared = tmp_path / "mesh.map"
    shared.write_text("drone-02=udpin://127.0.0.1:14550#sysid=1  # bench radio\n", encoding="utf-8")
    explicit = parse_map(["drone-01=udp://:14550#sysid=3", str(shared)])
    assert explicit == {"drone-01": "udp://:14550#sysid=3", "drone-02": "udpin://127.0.0.1:14550#sysid=1"}
    pairs = match(DRONES, ["udpin://127.0.0.1:14550", EPS[0]], explicit)  # --ports 14550 is taken by the map
    assert pairs == [("drone-01", "udp://:14550#sysid=3"), ("drone-02", "udpin://127.0.0.1:14550#sysid=1"),
                     ("drone-03", EPS[0])]  # fmt: skip
    with pytest.raises(MatchError, match=r"drone-01 and drone-02 both mapped to udpin://1\.2\.3\.4:14550#sysid=3"):
        match(DRONES[:2], [], parse_map(["drone-01=udp://:14550#sysid=3", "drone-02=udpin://1.2.3.4:14550#sysid=3"]))
    with pytest.raises(EndpointError, match=r"1\.\.255"):
        parse_map(["drone-01=udp://:14550#sysid=256"])
    with pytest.raises(EndpointError, match=r"1\.\.255"):
        parse_map(["drone-01=udp://:14550#id=3"])
