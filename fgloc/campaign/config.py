"""``campaign.yaml``: the flights of a campaign and what they share, read strictly.

::

    campaign:
      name: field-day                 # optional
      sites:                          # optional: one landmark map each (default: one site "site")
        field: {}
      drones:                         # optional: one lens and readout each (default: one drone "drone")
        quad: {mount_mean_sigma: 0.005}   # optional: the misalignments scatter about one shared mount
      flights:                        # the flight folders, relative to the campaign folder
        - {folder: flight_00, site: field, drone: quad}
        - {folder: flight_01}         # site and drone default to the only one declared

Shared by the flights of one ``site``: the landmark positions and yaws (one map).  Shared by
the flights of one ``drone``: the lens (``K``, plumb_bob ``dist``) and the rolling shutter's
readout time.  Per flight: the poses, O_LA, the time offset and the camera misalignment (the
autopilot's attitude bias changes from one power-up to the next).  Unknown keys, a missing
flight folder, a flight naming an undeclared site or drone and a folder listed twice are one
:class:`~fgloc.errors.ConfigError` naming the file, line and key.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from fgloc.config import _at_line, from_mapping, load_yaml
from fgloc.errors import ConfigError

CAMPAIGN_FILE = "campaign.yaml"


@dataclass(frozen=True)
class FlightEntry:
    folder: str
    site: str | None = None
    drone: str | None = None


@dataclass(frozen=True)
class SiteEntry:
    """A site: its flights' landmarks.yaml, which must agree."""


@dataclass(frozen=True)
class DroneEntry:
    """A drone: its flights' camera.yaml, which must agree.  ``mount_mean_sigma`` (rad, per
    axis): when given, the flights' camera misalignments scatter by this much about one
    shared mean (the camera's mount; the scatter is the autopilot's attitude bias from one
    power-up to the next), estimated with the map and lens."""

    mount_mean_sigma: float | None = None


@dataclass(frozen=True)
class CampaignFile:
    flights: tuple[FlightEntry, ...]
    name: str = "campaign"
    sites: dict[str, SiteEntry] = field(default_factory=dict)
    drones: dict[str, DroneEntry] = field(default_factory=dict)


@dataclass(frozen=True)
class CampaignFlight:
    """One flight of a campaign: its name (the folder as written), folder (resolved), index
    (its key namespace), site and drone (names) and their indices."""

    name: str
    folder: Path
    index: int
    site: str
    drone: str
    site_index: int
    drone_index: int
    mount_mean_sigma: float | None = None


@dataclass(frozen=True)
class Campaign:
    root: Path
    path: Path
    name: str
    flights: tuple[CampaignFlight, ...]
    sites: tuple[str, ...]
    drones: tuple[str, ...]

    def by_name(self, name: str) -> CampaignFlight:
        for f in self.flights:
            if f.name == name:
                return f
        raise KeyError(name)


def _group(value, names: tuple[str, ...], default: str, where: str) -> str:
    if value is None:
        if len(names) > 1:
            raise ConfigError(f"{where}: missing key (the campaign declares {len(names)}: {', '.join(names)})")
        return names[0] if names else default
    if names and value not in names:
        raise ConfigError(f"{where}: {value!r} is not declared (expected one of: {', '.join(names)})")
    return value


def load_campaign(path) -> Campaign:
    """Read ``campaign.yaml`` (a file, or a folder holding one)."""
    path = Path(path)
    if path.is_dir():
        path = path / CAMPAIGN_FILE
    if not path.exists():
        raise ConfigError(f"{path}: no such file (a campaign folder holds {CAMPAIGN_FILE})")
    data = load_yaml(path)
    if set(data) != {"campaign"}:
        extra = sorted(set(data) - {"campaign"})
        if extra:
            raise _at_line(ConfigError(f"{path}: unknown key '{extra[0]}' (expected: campaign)"), data, extra[0])
        raise ConfigError(f"{path}: missing key 'campaign'")
    section = data["campaign"]
    where = f"{path}: campaign"
    if not isinstance(section, dict):
        raise ConfigError(f"{where}: expected a mapping, got {type(section).__name__}")
    cf = from_mapping(CampaignFile, section, where)
    if not cf.flights:
        raise ConfigError(f"{where}.flights: the campaign names no flight")
    root = path.parent
    sites, drones = tuple(cf.sites), tuple(cf.drones)
    flights, seen = [], {}
    lines = section["flights"]
    for i, fe in enumerate(cf.flights):
        at = f"{where}.flights[{i}]"
        line = getattr(lines[i], "line_of", {}).get("folder")
        at_line = f"{path}: line {line}: campaign.flights[{i}]" if line else at
        if fe.folder in seen:
            raise ConfigError(f"{at_line}.folder: {fe.folder!r} is listed twice (also flights[{seen[fe.folder]}])")
        seen[fe.folder] = i
        folder = (root / fe.folder)
        if not folder.is_dir():
            raise ConfigError(f"{at_line}.folder: flight folder {fe.folder!r} not found in {root}")
        site = _group(fe.site, sites, "site", f"{at_line}.site")
        drone = _group(fe.drone, drones, "drone", f"{at_line}.drone")
        flights.append((fe.folder, folder, site, drone))
    site_names = sites or tuple(dict.fromkeys(f[2] for f in flights))
    drone_names = drones or tuple(dict.fromkeys(f[3] for f in flights))
    for name, d in cf.drones.items():
        if d.mount_mean_sigma is not None and not d.mount_mean_sigma > 0:
            raise ConfigError(f"{where}.drones.{name}.mount_mean_sigma: expected a positive number of radians, "
                              f"got {d.mount_mean_sigma!r}")
    out = tuple(CampaignFlight(name, folder, i, site, drone, site_names.index(site), drone_names.index(drone),
                               cf.drones[drone].mount_mean_sigma if drone in cf.drones else None)
                for i, (name, folder, site, drone) in enumerate(flights))
    return Campaign(root=root, path=path, name=cf.name, flights=out, sites=site_names, drones=drone_names)


def campaign_text(folders, name: str = "campaign", site: str = "site", drone: str = "drone") -> str:
    """The text of a campaign.yaml naming ``folders`` (one site, one drone)."""
    rows = "\n".join(f"    - {{folder: {f}, site: {site}, drone: {drone}}}" for f in folders)
    return (f"# the flights of one campaign and what they share (fgloc campaign)\n"
            f"campaign:\n  name: {name}\n  sites:\n    {site}: {{}}\n  drones:\n    {drone}: {{}}\n"
            f"  flights:\n{rows}\n")
