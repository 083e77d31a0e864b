"""What the two single environments share: one hopper's row of the batch's info, and the
recorded episode (as a result, as the HTML replay) with the live viewer it may show in.

Each environment keeps its own ``episode_result`` (its docstring says how often it
samples) and hands the shared part its recorder.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .options import refuse
from .render import EpisodeRecorder, LiveView


def info_row(info: dict[str, np.ndarray], i: int) -> dict[str, Any]:
    """Hopper ``i``'s info from the batch's arrays: floats (and the status string)."""
    return {k: (v[i] if v.dtype == object else float(v[i])) for k, v in info.items()}


def recorded_episode(recorder: EpisodeRecorder | None) -> Any:
    """The recorder's episode as a SimResult, or an error naming ``record_episode``."""
    if recorder is None:
        raise refuse(
            "record_episode",
            False,
            "the episode was not recorded: make the environment with record_episode=True "
            "(or render_mode='human')",
        )
    return recorder.result()


class EpisodeReplay:
    """The HTML replay of the recorded episode and the live viewer's end, for an
    environment with ``core.hopper``, ``_live`` and :meth:`episode_result`."""

    core: Any
    _live: LiveView | None

    def episode_result(self) -> Any:
        """The recorded episode as a SimResult: each environment defines it."""
        raise NotImplementedError

    def export_html(self, path: Any) -> Any:
        """Write the episode so far as hopperpin's HTML replay; the path written."""
        from ..viz import export_html

        return export_html(self.episode_result(), path, self.core.hopper)

    def close(self) -> None:
        """Stop the live viewer, if it was started."""
        if self._live is not None:
            self._live.close()
            self._live = None
