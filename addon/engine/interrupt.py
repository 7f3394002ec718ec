"""Ctrl+C as a cancel: a script that renders through the bpy module, stopped from its terminal, keeps its
partial image and gets "cancelled", as Esc gives, instead of a KeyboardInterrupt traceback.

Apart from ``final_render`` (which imports warp-lang) so that the engine puts it in place before that import: a
first render's imports take a second or more on a clean install, and a Ctrl+C then must cancel too."""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager


@contextmanager
def interrupt_stops(flag: threading.Event):
    """While it is in effect, SIGINT (Ctrl+C in the terminal of a script that renders through the bpy module)
    sets ``flag``, which stops the render as Esc does (the partial image kept), instead of raising
    KeyboardInterrupt in the middle of a pass. Only where Python's own handler is in place and this is the main
    thread: Blender's executable has a handler of its own (in background mode it sets the break flag that
    ``engine.test_break`` reads), which is left alone."""
    if threading.current_thread() is not threading.main_thread() \
            or signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        yield
        return
    previous = signal.signal(signal.SIGINT, lambda signum, frame: flag.set())
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
