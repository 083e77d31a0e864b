"""What the two single environments share: one hopper's row of the batch's info, the
frames and the live viewer, and the recorded episode as a result and as the HTML replay.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hopperpin.envs.options import refuse
from hopperpin.envs.render import EpisodeRecorder, FrameRenderer, LiveView


def info_row(info: dict[str, np.ndarray], i: int) -> dict[str, Any]:
    """Hopper ``i``'s info from the batch's arrays: floats (and the status string)."""
    return {k: (v[i] if v.dtype == object else float(v[i])) for k, v in info.items()}


class EpisodeReplay:
    """Rendering and the recorded episode, for an environment with ``core`` (its one-hopper
    batch: ``hopper``, ``config``, ``state(0)``), ``render_mode``, ``width``, ``height``,
    ``_recorder`` (an :class:`~hopperpin.envs.render.EpisodeRecorder` or ``None``),
    ``_frames`` and ``_live`` (``None`` until first used), and its id as ``env_id``."""

    env_id: str
    core: Any
    render_mode: str | None
    width: int
    height: int
    _recorder: EpisodeRecorder | None
    _frames: FrameRenderer | None
    _live: LiveView | None

    def render(self) -> np.ndarray | None:
        """The frame now (``rgb_array``), or the episode so far played live (``human``)."""
        if self.render_mode == "rgb_array":
            if self._frames is None:
                profile = self.core.config.ground.profile
                self._frames = FrameRenderer(self.core.hopper, self.width, self.height, profile)
            return self._frames.draw(*self.core.state(0))
        if self.render_mode == "human":
            assert self._recorder is not None
            if self._live is None:
                self._live = LiveView(self.core.hopper, f"hopperpin: {self.env_id}")
            self._live.show(self._recorder.result())
        return None

    def episode_result(self) -> Any:
        """The episode so far as a :class:`~hopperpin.engine.results.SimResult`, as the
        environment samples it (with ``record_episode=True`` or ``render_mode="human"``)."""
        if self._recorder is None:
            raise refuse(
                "record_episode",
                False,
                "the episode was not recorded: make the environment with record_episode=True "
                "(or render_mode='human')",
            )
        return self._recorder.result()

    def export_html(self, path: Any) -> Any:
        """Write the episode so far as hopperpin's HTML replay; the path written."""
        from hopperpin.viz import export_html

        return export_html(self.episode_result(), path, self.core.hopper)

    def close(self) -> None:
        """Stop the live viewer, if it was started."""
        if self._live is not None:
            self._live.close()
            self._live = None
