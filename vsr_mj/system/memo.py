"""`Memo`: values a process made once, kept by a key (a digest of everything they are made of).

For values that cost far more to make than their key costs to compute: a model's stability
analysis (`vsr_mj.physics.stability`), a robot's MJCF text (`vsr_mj.body.robot`). At most `size`
are kept, the least recently used dropped first; safe to share between threads.
"""

from __future__ import annotations

import collections
import threading
from collections.abc import Callable, Hashable
from typing import Generic, TypeVar

V = TypeVar("V")


class Memo(Generic[V]):
    def __init__(self, size: int) -> None:
        self.size = size
        self._items: collections.OrderedDict[Hashable, V] = collections.OrderedDict()
        self._lock = threading.Lock()

    def get(self, key: Hashable, make: Callable[[], V]) -> V:
        """The value kept for `key`, or `make()`'s, kept (made outside the lock: two threads asking
        for one key at once may each make it, alike)."""
        with self._lock:
            if key in self._items:
                self._items.move_to_end(key)
                return self._items[key]
        value = make()
        with self._lock:
            self._items[key] = value
            while len(self._items) > self.size:
                self._items.popitem(last=False)
        return value

    def clear(self) -> None:
        with self._lock:
            self._items.clear()
