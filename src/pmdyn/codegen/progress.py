"""Progress messages for generation steps that take more than a few seconds.

A stage prints nothing if it finishes within ``threshold`` seconds; otherwise it announces itself and,
at the end, its duration. Messages go to stderr when it is a terminal or when PMDYN_PROGRESS=1
(the ``pmdyn`` command sets it); PMDYN_PROGRESS=0 silences them.
"""

import os
import sys
import threading
import time
from contextlib import contextmanager


def _enabled():
    flag = os.environ.get("PMDYN_PROGRESS")
    if flag is not None:
        return flag not in ("0", "", "false", "no")
    return sys.stderr.isatty()


@contextmanager
def stage(message, threshold=2.0):
    if not _enabled():
        yield
        return
    t0 = time.perf_counter()
    announced = threading.Event()

    def announce():
        announced.set()
        print(f"pmdyn: {message} ...", file=sys.stderr, flush=True)

    timer = threading.Timer(threshold, announce)
    timer.daemon = True
    timer.start()
    try:
        yield
    finally:
        timer.cancel()
        if announced.is_set():
            print(f"pmdyn: {message}: done in {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)


class ticker:
    """A progress line for a long loop, on a terminal only: ``tick(text)`` redraws ``pmdyn: <label>: <text>``
    in place (``\\r``) at most every ``every`` seconds, starting ``after`` seconds in; ``close()`` erases it.
    Off the terminal (files, pipes, notebooks) or with PMDYN_PROGRESS=0 it prints nothing."""

    def __init__(self, label, every=0.5, after=0.5, stream=None):
        self.label, self.every = label, every
        self.stream = sys.stderr if stream is None else stream
        flag = os.environ.get("PMDYN_PROGRESS")
        try:
            tty = self.stream.isatty()
        except (AttributeError, ValueError):
            tty = False
        self.enabled = tty and flag not in ("0", "false", "no")
        self.next = time.monotonic() + after
        self.width = 0

    def __call__(self, text):
        if not self.enabled:
            return
        now = time.monotonic()
        if now < self.next:
            return
        self.next = now + self.every
        line = f"pmdyn: {self.label}: {text}"
        self.stream.write("\r" + line.ljust(self.width))
        self.stream.flush()
        self.width = len(line)

    def close(self):
        if self.enabled and self.width:
            self.stream.write("\r" + " " * self.width + "\r")
            self.stream.flush()
            self.width = 0
