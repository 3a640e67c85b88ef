"""Whether other Python threads run during a call: a thread ticks every millisecond while
the call runs; a call holding the GIL leaves one gap as long as itself."""

import threading
import time

import numpy as np


def longest_pause(call):
    """``call()``'s result, how long it took (s), and the longest gap between ticks in it."""
    ticks, done = [], threading.Event()

    def tick():
        while not done.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.001)

    ticker = threading.Thread(target=tick)
    ticker.start()
    time.sleep(0.01)
    start = time.perf_counter()
    out = call()
    end = time.perf_counter()
    done.set()
    ticker.join()
    gaps = np.diff([start, *[t for t in ticks if start <= t <= end], end])
    return out, end - start, gaps.max()
