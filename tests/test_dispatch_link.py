"""The vehicle link's telemetry pumps (dispatch/link.py): a stream that ends is subscribed again."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator

import pytest
from mavsdk.exceptions import MavsdkError

from uavmission.dispatch import link as link_module


def test_a_stream_that_ends_or_fails_is_subscribed_again(monkeypatch: pytest.MonkeyPatch) -> None:
    """The first subscription yields two values and ends, the second fails with a MavsdkError after one, the
    third yields on: the pump hands every value on in order and keeps going until it is cancelled (before,
    one ended subscription left the state it feeds stale for the rest of the flight)."""
    monkeypatch.setattr(link_module, "PUMP_RETRY_S", 0.0)
    rounds: list[int] = []
    got: list[int] = []

    def subscribe() -> AsyncIterator[int]:
        k = len(rounds)
        rounds.append(k)

        async def gen() -> AsyncIterator[int]:
            if k == 0:
                yield 1
                yield 2
                return
            if k == 1:
                yield 3
                raise MavsdkError("stream lost")
            for v in range(4, 100):
                yield v
                await asyncio.sleep(0)

        return gen()

    async def run() -> None:
        task = asyncio.create_task(link_module._pump(subscribe, got.append))
        for _ in range(10_000):  # event-loop turns, not seconds: a pump that stopped leaves got short
            if len(got) >= 10:
                break
            await asyncio.sleep(0)
        task.cancel()
        with pytest.raises(asyncio.CancelledError):
            await task

    asyncio.run(run())
    assert got[:10] == list(range(1, 11)) and rounds[:3] == [0, 1, 2]
