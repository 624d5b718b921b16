"""Rendering: highway-env's viewer with a fixed view and the risk shadowing overlay.

The overlay holds what a caller wants to show of the filter: reachability areas (drawn red
and semi-transparent over the road, under the vehicles) and the ids of filtered agents
(crossed out with a dark X and a ring). It is per viewer instance; nothing is stored on
highway-env's classes (unlike ``EnvViewer.set_agent_display``).
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterable, Iterator, Mapping

import numpy as np
import pygame
import shapely
from highway_env.envs.common.graphics import EnvViewer
from highway_env.road.graphics import RoadGraphics, WorldSurface
from highway_env.vehicle.kinematics import Vehicle

__all__ = ["AREA_COLOR", "FILTERED_COLOR", "Overlay", "OverlayViewer"]

AREA_COLOR = (220, 30, 30, 90)  # RGBA: red, semi-transparent
AREA_EDGE_COLOR = (180, 0, 0, 200)
FILTERED_COLOR = (40, 40, 40)


@contextlib.contextmanager
def _runtime_dir_for_sdl() -> Iterator[None]:
    """Set ``XDG_RUNTIME_DIR`` while SDL initialises the display, where none is set.

    Without it SDL's video init prints ``error: XDG_RUNTIME_DIR is invalid or not set in the
    environment.`` on headless machines (``rgb_array`` as well as ``human``). The variable
    is set to the temporary folder for the init only and removed afterwards: the process
    environment is left as it was (nothing is changed at import).
    """
    if os.environ.get("XDG_RUNTIME_DIR"):
        yield
        return
    os.environ["XDG_RUNTIME_DIR"] = tempfile.gettempdir()
    try:
        yield
    finally:
        os.environ.pop("XDG_RUNTIME_DIR", None)


class Overlay:
    """What the viewer draws on top of the road: reachability areas and filtered agents.

    Args:
        areas: Polygon per agent id (e.g. ``ShadowingResult.areas``), or None for none.
        filtered: Ids of the agents to mark as filtered.
    """

    def __init__(
        self,
        areas: Mapping[str, shapely.Geometry] | None = None,
        filtered: Iterable[str] = (),
    ) -> None:
        self.areas = dict(areas or {})
        self.filtered = frozenset(filtered)

    def draw_areas(self, surface: WorldSurface) -> None:
        """Draw every area as a semi-transparent red polygon."""
        if not self.areas:
            return
        layer = pygame.Surface(surface.get_size(), pygame.SRCALPHA)
        for geometry in self.areas.values():
            for part in shapely.get_parts(geometry):
                if part.is_empty or part.geom_type != "Polygon":
                    continue
                pixels = [surface.vec2pix(xy) for xy in np.asarray(part.exterior.coords)]
                if len(pixels) >= 3:
                    pygame.draw.polygon(layer, AREA_COLOR, pixels)
                    pygame.draw.polygon(layer, AREA_EDGE_COLOR, pixels, width=1)
        surface.blit(layer, (0, 0))

    def draw_filtered(self, surface: WorldSurface, vehicles: Iterable[Vehicle]) -> None:
        """Cross out every filtered vehicle."""
        for vehicle in vehicles:
            if getattr(vehicle, "agent_id", None) not in self.filtered:
                continue
            center = surface.vec2pix(vehicle.position)
            radius = max(surface.pix(0.5 * vehicle.LENGTH), 4)
            arm = max(surface.pix(0.35 * vehicle.LENGTH), 3)
            pygame.draw.circle(surface, FILTERED_COLOR, center, radius, width=2)
            x, y = center
            pygame.draw.line(surface, FILTERED_COLOR, (x - arm, y - arm), (x + arm, y + arm), 3)
            pygame.draw.line(surface, FILTERED_COLOR, (x - arm, y + arm), (x + arm, y - arm), 3)


class OverlayViewer(EnvViewer):
    """highway-env's ``EnvViewer`` with a fixed view centre and an :class:`Overlay`.

    The env's config key ``"view_center"`` (``[x, y]`` in metres) fixes the view; None
    follows the ego as highway-env does.
    """

    def __init__(self, env: object, config: dict | None = None) -> None:
        with _runtime_dir_for_sdl():
            super().__init__(env, config)  # pygame.display.init(), and the window if any
        self.overlay = Overlay()

    def window_position(self) -> np.ndarray:
        """Return the world position at the centre of the view [m]."""
        center = self.env.config.get("view_center")
        if center is not None:
            return np.asarray(center, dtype=float)
        return super().window_position()

    def display(self) -> None:
        """Draw road, overlay areas, vehicles and filtered marks, and show them."""
        if not self.enabled:
            return
        self.sim_surface.move_display_window_to(self.window_position())
        RoadGraphics.display(self.env.road, self.sim_surface)
        self.overlay.draw_areas(self.sim_surface)
        RoadGraphics.display_traffic(
            self.env.road,
            self.sim_surface,
            simulation_frequency=self.env.config["simulation_frequency"],
            offscreen=self.offscreen,
        )
        self.overlay.draw_filtered(self.sim_surface, self.env.road.vehicles)
        if not self.offscreen:
            self.screen.blit(self.sim_surface, (0, 0))
            if self.env.config["real_time_rendering"]:
                self.clock.tick(self.env.config["simulation_frequency"])
            pygame.display.flip()
