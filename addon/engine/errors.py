"""An error log for one render: warnings collected during export and upload, de-duplicated and counted, then
reported through ``RenderEngine.report`` so that the user sees them in the status bar and the Info editor.
One bad object never aborts a render (as in BlendLuxCore): its converter records a warning and moves on.
"""

from __future__ import annotations


class ExportError(Exception):
    """A problem that makes the render impossible (no camera, say): reported as an ERROR, the render stops."""


class ErrorLog:
    def __init__(self):
        self._counts: dict[str, int] = {}

    def warn(self, message: str) -> None:
        self._counts[message] = self._counts.get(message, 0) + 1

    @property
    def messages(self) -> list[str]:
        return [m if n == 1 else f"{m} (x{n})" for m, n in self._counts.items()]

    def report_to(self, engine) -> None:
        for message in self.messages:
            engine.report({"WARNING"}, f"Warp Trace: {message}")
