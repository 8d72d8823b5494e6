"""An asyncio loop on a thread of its own: where each station runs aiortc, away from its arm-frame threads."""

from __future__ import annotations

import asyncio
import contextlib
import threading
from collections.abc import Coroutine
from typing import Any, TypeVar

T = TypeVar("T")


class LoopThread:
    """Runs an event loop on a daemon thread until :meth:`stop`; coroutines are handed to it from any thread."""

    def __init__(self, name: str = "telearm-video") -> None:
        self.loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self.loop.run_forever, name=name, daemon=True)
        self._thread.start()

    def call(self, coro: Coroutine[Any, Any, T], timeout: float = 10.0) -> T:
        """Run ``coro`` on the loop and wait for its result (never from the loop's own thread)."""
        return asyncio.run_coroutine_threadsafe(coro, self.loop).result(timeout)

    def submit(self, coro: Coroutine[Any, Any, Any]) -> None:
        """Run ``coro`` on the loop without waiting; dropped when the loop has stopped."""
        try:
            asyncio.run_coroutine_threadsafe(coro, self.loop)
        except RuntimeError:  # the loop is closed: the station is stopping
            coro.close()

    def stop(self, last: Coroutine[Any, Any, Any] | None = None, timeout: float = 10.0) -> None:
        """Run ``last`` (the caller's clean-up), cancel every task left, stop the loop and close it."""
        if self._thread.is_alive():
            with contextlib.suppress(Exception):
                self.call(self._finish(last), timeout)
            self.loop.call_soon_threadsafe(self.loop.stop)
            self._thread.join(timeout=5)
        elif last is not None:
            last.close()
        if not self._thread.is_alive() and not self.loop.is_closed():
            self.loop.close()

    async def _finish(self, last: Coroutine[Any, Any, Any] | None) -> None:
        if last is not None:
            await last
        # what aiortc leaves behind closed connections (ICE consent checks, DTLS readers)
        tasks = [t for t in asyncio.all_tasks() if t is not asyncio.current_task()]
        for t in tasks:
            t.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
