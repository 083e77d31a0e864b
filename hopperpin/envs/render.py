"""What an environment shows and keeps: frames, the live view, the episode as a run.

* :class:`EpisodeRecorder`: the engine's state of one hopper, sampled as the episode goes,
  turned into a :class:`~hopperpin.engine.results.SimResult` (the derived channels, the hop
  record and the contact events included), which everything that shows a run takes:
  :func:`hopperpin.viz.html.export_html` writes it as the HTML replay.
* :class:`FrameRenderer`: ``render_mode="rgb_array"``, the planar robot drawn with
  matplotlib's Agg backend (no display, no OpenGL): the ground with a tick every half
  metre, the foot, shank, thigh and body, the contact forces, the simulated time.
* :class:`LiveView`: ``render_mode="human"``, the episode in hopperpin's meshcat viewer
  (:mod:`hopperpin.viz`), served on 127.0.0.1 only and played at real time.

matplotlib and meshcat are imported only when a frame is drawn or the viewer started.
"""

from __future__ import annotations

import contextlib
import io
import math
import time
from dataclasses import replace
from typing import Any

import numpy as np

from hopperpin.engine.compiled import CompiledBatch
from hopperpin.engine.recording import make_result
from hopperpin.engine.results import SimResult
from hopperpin.params import GroundProfile
from hopperpin.robot.chain import Chain
from hopperpin.robot.model import HopperModel
from hopperpin.run.scenarios import RunConfig
from hopperpin.world.terrain import Terrain

#: Engine state -> log channel, and the channel's shape per sample.
_CHANNELS: dict[str, tuple[str, tuple[int, ...]]] = {
    "t": ("t", ()),
    "q": ("q", (6,)),
    "v": ("v", (6,)),
    "a": ("a", (6,)),
    "tau": ("tau", (3,)),
    "contact_force": ("forces", (2, 2)),
    "contact_impulse": ("impulse", (2, 2)),
    "ground": ("ground", (2, 2)),
    "contact_mode": ("modes", (2,)),
    "phase": ("phase", ()),
    "spring_force": ("spring_force", (2,)),
    "spring_stiffness": ("spring_stiffness", ()),
    "contact_normal": ("normals", (2, 2)),
    "push_force": ("push_force", (2,)),
    "push_impulse": ("push_impulse", (2,)),
    "actuator_work": ("work_actuator", ()),
    "contact_work": ("work_contact", ()),
    "push_work": ("work_push", ()),
}
_INTEGER_CHANNELS = {"contact_mode": np.int8, "phase": np.int8}


class EpisodeRecorder:
    """Samples one hopper of a batch as an episode goes, and makes a SimResult of them.

    Args:
        batch: The engine.
        index: The hopper.
        config: The run configuration the environment was made from (recorded).
        name: What made the run (stored in the result's record, ``extra``).
    """

    def __init__(self, batch: CompiledBatch, index: int, config: RunConfig, name: str) -> None:
        self.batch = batch
        self.index = index
        self.config = config
        self.name = name
        self._samples: list[dict[str, Any]] = []

    def __len__(self) -> int:
        return len(self._samples)

    def restart(self) -> None:
        """A new episode: forget the samples, take the state now as the first."""
        self._samples.clear()
        self.sample()

    def sample(self) -> None:
        """Take the hopper's state now as the next sample (a repeated time is skipped)."""
        state = self.batch.snapshot(self.index)
        if self._samples and self._samples[-1]["step_index"] == state["step_index"]:
            return
        self._samples.append(state)

    def result(self) -> SimResult:
        """The episode so far as a run: its samples, how it stands, its hops and events.

        An episode still going, or cut by a time limit, is ``completed``; its record's
        ``sim.duration`` is the time the episode has run.
        """
        batch, i = self.batch, self.index
        n = len(self._samples)
        log: dict[str, np.ndarray] = {}
        for channel, (key, shape) in _CHANNELS.items():
            values = [s[key] for s in self._samples]
            dtype = _INTEGER_CHANNELS.get(channel, np.float64)
            log[channel] = np.asarray(values, dtype=dtype).reshape(1, n, *shape)
        stop, _, events = batch.outcome(i)
        if stop.status == "running":
            stop = replace(stop, status="completed")
        sim = batch.sim
        elapsed = float(log["t"][0, -1] - log["t"][0, 0])
        sim = replace(sim, duration=max(elapsed, sim.dt))
        return make_result(
            batch.hopper,
            log,
            0,
            n,
            stop,
            events,
            controller=batch.controllers[i],
            sim=sim,
            ground=self.config.ground,
            engine="compiled",
            wall_time=0.0,
            hops=batch.hops(i),
            events_located=batch.events_located(i),
            info={
                "scenario": self.config.name,
                "config": self.config.to_dict(),
                "extra": {"environment": self.name},
            },
        )


# ----------------------------------------------------------------------------- frames
#: Height of the world the frame shows, from just below the ground [m].
VIEW_HEIGHT = 1.2
#: The ground line's height in the frame, from its bottom [m].
VIEW_GROUND = 0.15
#: Contact-force arrow length per newton [m/N].
FORCE_SCALE = 5.0e-4
_LINK_COLOR = "#1f4e79"
_FOOT_COLOR = "#444444"
_FORCE_COLOR = "#9467bd"
_GROUND_COLOR = "#8c8c8c"


class FrameRenderer:
    """The planar robot and the ground drawn into an RGB array, following the hip.

    Args:
        hopper: The robot model (the chain's offsets, contact points and link centres are
            read from it).
        width, height: The frame's size [pixels].
        profile: The ground's shape (``None``: the flat floor); off the flat floor the view
            follows the ground beneath the hip up and down.
    """

    def __init__(
        self, hopper: HopperModel, width: int, height: int, profile: GroundProfile | None = None
    ) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.chain = Chain.of(hopper)
        self.width, self.height = width, height
        dpi = 100.0
        self.figure = Figure(figsize=(width / dpi, height / dpi), dpi=dpi, facecolor="#f4f6fb")
        self.canvas = FigureCanvasAgg(self.figure)
        ax = self.axes = self.figure.add_axes((0.0, 0.0, 1.0, 1.0))
        ax.set_axis_off()
        ax.set_facecolor("#f4f6fb")
        self.view_width = VIEW_HEIGHT * width / height
        ax.set_ylim(-VIEW_GROUND, VIEW_HEIGHT - VIEW_GROUND)
        terrain = Terrain(profile) if profile is not None else None
        self._terrain = None if terrain is None or terrain.is_flat else terrain
        if self._terrain is None:
            ax.axhline(0.0, color=_GROUND_COLOR, linewidth=2.0)
        (self._ground,) = ax.plot([], [], color=_GROUND_COLOR, linewidth=2.0)
        (self._ticks,) = ax.plot([], [], color=_GROUND_COLOR, linewidth=1.0)
        (self._foot,) = ax.plot([], [], color=_FOOT_COLOR, linewidth=4.0, solid_capstyle="round")
        (self._leg,) = ax.plot([], [], color=_LINK_COLOR, linewidth=4.0, marker="o", markersize=5.0)
        (self._body,) = ax.plot([], [], color=_LINK_COLOR, linewidth=6.0, solid_capstyle="round")
        (self._forces,) = ax.plot([], [], color=_FORCE_COLOR, linewidth=2.0)
        self._clock = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", fontsize=9)

    def draw(self, q: np.ndarray, forces: np.ndarray, t: float) -> np.ndarray:
        """The frame of configuration ``q`` with the contact ``forces`` (f_x, f_z of heel
        and toe [N]) at time ``t`` [s]: an array (height, width, 3) of uint8."""
        s = self.chain.evaluate(q.tolist(), [0.0] * 6)
        x, z = float(q[0]), float(q[1])
        knee = (x + s.knee[0], z + s.knee[1])
        hip = (x + s.leg[0], z + s.leg[1])
        body = (x + s.centres[3][0], z + s.centres[3][1])
        heel = (x + s.soles[0][0], z + s.soles[0][1])
        toe = (x + s.soles[1][0], z + s.soles[1][1])
        self._foot.set_data([heel[0], x, toe[0], heel[0]], [heel[1], z, toe[1], heel[1]])
        self._leg.set_data([x, knee[0], hip[0]], [z, knee[1], hip[1]])
        # The body from the hip through its centre of mass, as far again beyond it.
        self._body.set_data([hip[0], 2 * body[0] - hip[0]], [hip[1], 2 * body[1] - hip[1]])
        fx, fy = [], []
        for (px, pz), (f_x, f_z) in zip((heel, toe), np.reshape(forces, (2, 2)), strict=True):
            if math.hypot(f_x, f_z) >= 1.0:
                fx += [px, px + FORCE_SCALE * f_x, math.nan]
                fy += [pz, pz + FORCE_SCALE * f_z, math.nan]
        self._forces.set_data(fx, fy)
        centre = hip[0] if math.isfinite(hip[0]) else 0.0
        lo, hi = centre - 0.5 * self.view_width, centre + 0.5 * self.view_width
        self.axes.set_xlim(lo, hi)
        ticks = np.arange(math.ceil(lo / 0.5), math.floor(hi / 0.5) + 1) * 0.5
        if self._terrain is None:
            tick_z = np.zeros(len(ticks))
        else:
            gx, gz = self._terrain.section(lo, hi)
            self._ground.set_data(gx, gz)
            tick_z = np.array([self._terrain.height(float(x)) for x in ticks])
            base = self._terrain.height(centre)
            self.axes.set_ylim(base - VIEW_GROUND, base + VIEW_HEIGHT - VIEW_GROUND)
        tick_x = np.repeat(ticks, 3)
        tick_y = np.column_stack((tick_z, tick_z - 0.03, np.full(len(ticks), math.nan))).ravel()
        self._ticks.set_data(tick_x, tick_y)
        self._clock.set_text(f"t = {t:.3f} s")
        self.canvas.draw()
        return np.asarray(self.canvas.buffer_rgba())[:, :, :3].copy()


# ----------------------------------------------------------------------------- live
class LiveView:
    """The episode in hopperpin's meshcat viewer, played at real time.

    The viewer's server is started at the first :meth:`show` (on 127.0.0.1 only; its
    address is printed) and stopped by :meth:`close`.

    Args:
        hopper: The robot model.
        title: The legend's title.
    """

    def __init__(self, hopper: HopperModel, title: str) -> None:
        self.hopper = hopper
        self.title = title
        self._server: Any = None
        self._scene: Any = None
        self._shown = 0
        self._clock: tuple[float, float] | None = None

    def restart(self) -> None:
        """A new episode: its time starts again."""
        self._shown = 0
        self._clock = None

    def show(self, result: SimResult) -> None:
        """Play the samples of ``result`` not shown yet, at real time."""
        from hopperpin.viz import HopperScene, require_meshcat, start_viewer_server
        from hopperpin.viz.html import legend_html
        from hopperpin.viz.scene import legend_entries

        if self._server is None:
            meshcat = require_meshcat()
            legend = legend_html(legend_entries(self.hopper), title=self.title)
            self._server, zmq_url, web_url = start_viewer_server(overlay=legend)
            print(f"meshcat viewer: {web_url}", flush=True)
            with contextlib.redirect_stdout(io.StringIO()):
                viewer = meshcat.Visualizer(zmq_url=zmq_url)
            self._scene = HopperScene(viewer, result, self.hopper)
        else:
            self._scene.extend(result)
        t = np.asarray(result.t, dtype=float)
        if self._clock is None:
            self._clock = (time.perf_counter(), float(t[0]))
        wall0, t0 = self._clock
        for k in range(min(self._shown, len(t) - 1), len(t)):
            delay = wall0 + (t[k] - t0) - time.perf_counter()
            if delay > 0.0:
                time.sleep(delay)
            self._scene.show(k)
        self._shown = len(t)

    def close(self) -> None:
        """Stop the viewer's server, if it was started."""
        if self._server is not None:
            from hopperpin.viz import stop_viewer_server

            stop_viewer_server(self._server)
            self._server = None
            self._scene = None
