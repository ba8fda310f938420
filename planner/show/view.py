"""What a picture looks like, without drawing anything: the picture formats, the camera and
the number of configurations a still picture draws (light to import: the command line's
parser reads its defaults)."""

from __future__ import annotations

from dataclasses import dataclass

#: The picture formats, by the output's extension.
SHOW_FORMATS: tuple[str, ...] = (".png", ".gif", ".html")
#: The camera's elevation and azimuth [deg] (matplotlib's convention).
DEFAULT_ELEV_DEG = 22.0
DEFAULT_AZIM_DEG = -60.0
#: Configurations a still picture draws, first and last included.
DEFAULT_WAYPOINTS = 5


@dataclass(frozen=True)
class View:
    """Where the camera looks from: elevation and azimuth [deg] (matplotlib's convention:
    azimuth about +z from +x, elevation above the x-y plane); ``waypoints``: how many
    configurations a still picture draws."""

    elev_deg: float = DEFAULT_ELEV_DEG
    azim_deg: float = DEFAULT_AZIM_DEG
    waypoints: int = DEFAULT_WAYPOINTS
