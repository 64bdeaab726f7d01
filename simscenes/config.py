"""Validated dataset configuration (YAML -> pydantic), with ``--set a.b=value`` overrides.

Unknown keys and out-of-range values raise ``ConfigError`` naming the field.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any, Literal, Optional

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from . import geometry as geo
from .errors import ConfigError
from .hashing import digest


class Strict(BaseModel):
    """Base of every config model: unknown keys are errors, assignments are validated, a number
    must be finite (no NaN or infinity)."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True, allow_inf_nan=False)


#: Cameras of the published datasets, as their tools (DSAC*, ACE, the setup scripts) describe
#: them: one focal length, principal point at the image centre in the integer pixel-centre
#: convention (so cx = W/2 + 0.5 here). Sources in docs/FORMAT.md ("Camera presets").
CAMERA_PRESETS = {
    "7scenes": {"width": 640, "height": 480, "focal": 525.0},  # setup_7scenes.py: focal_length = 525.0
    "12scenes": {"width": 640, "height": 480, "focal": 572.0},  # info.txt m_calibrationDepthIntrinsic
    "cambridge": {"width": 854, "height": 480, "focal": 740.0},  # DSAC*'s 480 px height; ~60 deg wide
}


class CameraConfig(Strict):
    """Pinhole camera. Either ``fov_y_deg`` or explicit ``fx, fy, cx, cy`` (pixels), or a
    ``preset`` (``7scenes``, ``12scenes``, ``cambridge``) that sets width, height and K (replacing
    ``width``, ``height`` and ``fov_y_deg`` from the same file)."""

    @model_validator(mode="before")
    @classmethod
    def _preset(cls, data):
        if not isinstance(data, dict) or data.get("preset") is None:
            return data
        data = dict(data)
        name = data.pop("preset")
        if name not in CAMERA_PRESETS:
            raise ValueError(f"camera.preset: unknown preset {name!r}; use one of {sorted(CAMERA_PRESETS)}")
        clash = sorted(k for k in ("fx", "fy", "cx", "cy") if data.get(k) is not None)
        if clash:
            raise ValueError(f"camera.preset {name!r} sets K; do not also give {clash}")
        p = CAMERA_PRESETS[name]
        K = geo.intrinsics_single_focal(p["focal"], p["width"], p["height"])
        return {
            **data,
            "width": p["width"],
            "height": p["height"],
            "fx": K[0, 0],
            "fy": K[1, 1],
            "cx": K[0, 2],
            "cy": K[1, 2],
        }

    width: int = Field(160, ge=8, le=8192)
    height: int = Field(120, ge=8, le=8192)
    fov_y_deg: float = Field(60.0, gt=0.0, lt=180.0)
    fx: Optional[float] = Field(None, gt=0.0)
    fy: Optional[float] = Field(None, gt=0.0)
    cx: Optional[float] = None
    cy: Optional[float] = None
    znear: float = Field(0.05, gt=0.0)
    zfar: float = Field(1000.0, gt=0.0)

    @model_validator(mode="after")
    def _explicit_all_or_none(self):
        given = [v is not None for v in (self.fx, self.fy, self.cx, self.cy)]
        if any(given) and not all(given):
            raise ValueError("camera: give all of fx, fy, cx, cy or none of them")
        if self.zfar <= self.znear:
            raise ValueError("camera: zfar must exceed znear")
        if self.cx is not None and not (0 <= self.cx <= self.width and 0 <= self.cy <= self.height):
            raise ValueError(
                f"camera: the principal point (cx, cy) = ({self.cx:g}, {self.cy:g}) must lie inside the "
                f"{self.width}x{self.height} image"
            )
        return self


class TextureConfig(Strict):
    """Appearance knobs. ``style``: rich (non-repeating procedural), plain (texture-less), repeated."""

    style: Literal["rich", "plain", "repeated"] = "rich"
    px_per_m: float = Field(48.0, gt=0.0, le=1024.0)
    max_size: int = Field(512, ge=8, le=4096)
    repeat_tile_m: float = Field(0.5, gt=0.0)


class AppearanceConfig(Strict):
    """How procedural scenes look from config ``version: 2`` on (version 1 keeps the old look).
    ``repetition``: 0 every tile, brick, plank and stain drawn on its own, 1 each surface an exact
    tiling (``textures.style: repeated`` and ``plain`` remain the ends beyond it); ``textureless``:
    the share of walls, ceilings and furniture left one flat colour; ``clutter``: small objects
    per square metre of floor (books, bottles, frames, switches, vents, radiators, clocks, rugs);
    ``light_variety``: the spread of the raster backend's per-room light colour and placement."""

    repetition: float = Field(0.0, ge=0.0, le=1.0)
    textureless: float = Field(0.1, ge=0.0, le=1.0)
    clutter: float = Field(1.5, ge=0.0, le=4.0)
    light_variety: float = Field(1.0, ge=0.0, le=1.0)


class IndoorConfig(Strict):
    """Rooms in a row along x, joined by doors. Sizes in metres."""

    rooms: int = Field(1, ge=1, le=6)
    size_min: tuple[float, float, float] = (5.0, 4.0, 2.6)
    size_max: tuple[float, float, float] = (8.0, 6.0, 3.2)
    furniture_per_room: int = Field(8, ge=0, le=60)
    door_width: float = Field(1.0, gt=0.3)
    door_height: float = Field(2.1, gt=1.0)

    @model_validator(mode="after")
    def _sizes(self):
        for a, b, name in zip(self.size_min, self.size_max, "xyz"):
            if not 0.0 < a <= b:
                raise ValueError(f"indoor.size_min/size_max: need 0 < min <= max on {name}, got {a}, {b}")
            if b > 30.0:
                raise ValueError(f"indoor.size_max: {name} size {b} m exceeds 30 m")
        if self.size_min[2] < 2.0:
            raise ValueError("indoor.size_min: ceiling height must be >= 2 m")
        if self.door_height >= self.size_min[2]:
            raise ValueError("indoor.door_height must be below the lowest ceiling (indoor.size_min[2])")
        return self


class OutdoorConfig(Strict):
    """A street between facades. Sizes in metres."""

    street_length: float = Field(60.0, ge=10.0, le=1000.0)
    street_width: float = Field(16.0, ge=4.0, le=200.0)
    buildings_per_side: int = Field(4, ge=1, le=40)
    building_height_range: tuple[float, float] = (8.0, 20.0)
    street_furniture: int = Field(12, ge=0, le=200)
    both_sides: bool = True

    @model_validator(mode="after")
    def _ranges(self):
        lo, hi = self.building_height_range
        if not 2.0 <= lo <= hi:
            raise ValueError("outdoor.building_height_range: need 2 <= min <= max")
        return self


def file_sha256(path: Path) -> str:
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _check_recorded(kind: str, path: str, recorded: str | None, actual: str) -> str:
    if recorded is not None and recorded != actual:
        raise ValueError(
            f"{kind} {path} has sha256 {actual[:16]}..., not the recorded {recorded[:16]}...: the file changed "
            "since this config (or dataset) was made"
        )
    return actual


class MeshConfig(Strict):
    """A scene from a mesh file (GLB/glTF, OBJ, PLY) loaded with trimesh. ``path`` is relative to
    the config file; ``sha256`` is filled on load (and checked when given), and identifies the
    scene in the dataset's digest instead of the path."""

    path: str
    sha256: Optional[str] = None
    up_axis: Literal["y", "z"] = "y"  # glTF and most tools: y; scans and CAD: often z
    scale: float = Field(1.0, gt=0.0)  # file units -> metres
    floor_z: Optional[float] = None  # floor height after up-axis and scale (default: the lowest point)
    enclosed: bool = True  # a room: rays from the free space must hit geometry (no holes to the sky)
    max_escaping: float = Field(0.02, ge=0.0, le=1.0)  # share of rays allowed to escape when enclosed
    cell_m: float = Field(0.1, ge=0.02, le=2.0)  # free-space grid resolution
    drop_degenerate: bool = False  # drop zero-area faces instead of refusing the mesh
    max_faces: int = Field(4_000_000, ge=1)
    max_file_mb: float = Field(1024.0, gt=0.0)
    sky_color: tuple[float, float, float] = (0.55, 0.7, 0.9)  # background where rays escape

    @model_validator(mode="after")
    def _file(self):
        p = Path(self.path)
        if not p.is_file():
            raise ValueError(f"mesh file not found: {p}")
        mb = p.stat().st_size / 2**20
        if mb > self.max_file_mb:
            raise ValueError(f"mesh file {p} is {mb:.0f} MB, above scene.mesh.max_file_mb = {self.max_file_mb:.0f}")
        if p.suffix.lower() not in (".glb", ".gltf", ".obj", ".ply", ".off", ".stl"):
            raise ValueError(f"mesh file {p}: unsupported type {p.suffix!r} (GLB, glTF, OBJ, PLY, OFF, STL)")
        sha = _check_recorded("mesh file", self.path, self.sha256, file_sha256(p))
        if self.sha256 is None:
            object.__setattr__(self, "sha256", sha)
        return self


class SceneConfig(Strict):
    kind: Literal["indoor", "outdoor", "mesh"] = "indoor"
    indoor: IndoorConfig = IndoorConfig()
    outdoor: OutdoorConfig = OutdoorConfig()
    mesh: Optional[MeshConfig] = None
    textures: TextureConfig = TextureConfig()
    appearance: Optional[AppearanceConfig] = None  # set from version 2 on (see DatasetConfig.version)

    @model_validator(mode="after")
    def _mesh(self):
        if self.kind == "mesh" and self.mesh is None:
            raise ValueError("scene.kind mesh needs scene.mesh: {path: FILE, ...}")
        return self


class SplitConfig(Strict):
    sequences: int = Field(2, ge=1, le=1000)
    frames: int = Field(16, ge=1, le=100000)


class GivenTrajectories(Strict):
    """Camera paths read from files instead of planned: each entry of ``train`` / ``test`` is one
    sequence, a 7-Scenes sequence folder (``frame-*.pose.txt``), a TUM file (``timestamp tx ty tz
    qx qy qz qw``) or a text file of camera-to-world matrices (16 numbers a line, row-major).
    Paths are relative to the config file. Poses are mapped into the scene by ``transform`` (a
    4x4 similarity, row-major, applied as T_scene = S T_file) after the mesh scene's own up-axis
    and scale when ``in_mesh_frame``."""

    train: list[str]
    test: list[str]
    format: Literal["auto", "7scenes", "tum", "matrix"] = "auto"
    every: int = Field(1, ge=1)  # keep every n-th pose
    transform: Optional[list[float]] = None
    in_mesh_frame: bool = True
    train_sha256: Optional[list[str]] = None
    test_sha256: Optional[list[str]] = None

    @model_validator(mode="after")
    def _files(self):
        from .trajectory_files import source_sha256

        if not self.train or not self.test:
            raise ValueError("trajectory.from needs at least one train and one test sequence")
        if self.transform is not None and len(self.transform) != 16:
            n = len(self.transform)
            raise ValueError(f"trajectory.from.transform must have 16 numbers (4x4 row-major), got {n}")
        for split in ("train", "test"):
            paths = getattr(self, split)
            shas = [source_sha256(Path(p)) for p in paths]  # raises for a missing path
            rec = getattr(self, f"{split}_sha256")
            if rec is not None:
                if len(rec) != len(paths):
                    raise ValueError(f"trajectory.from.{split}_sha256 has {len(rec)} entries for {len(paths)} paths")
                for p, r, a in zip(paths, rec, shas):
                    _check_recorded("trajectory", p, r, a)
            object.__setattr__(self, f"{split}_sha256", shas)
        return self


class TrajectoryConfig(Strict):
    """Camera paths: smooth splines through control points, looking ahead with a smooth offset,
    or given in files (``from``)."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True, populate_by_name=True)

    from_: Optional[GivenTrajectories] = Field(None, alias="from")
    train: SplitConfig = SplitConfig()
    test: SplitConfig = SplitConfig(sequences=1, frames=16)
    speed_mps: float = Field(0.5, gt=0.0, le=50.0)
    fps: float = Field(10.0, gt=0.0, le=240.0)
    frame_step: int = Field(1, ge=1, le=1000)
    height_range: tuple[float, float] = (1.2, 1.8)
    pitch_range_deg: tuple[float, float] = (-15.0, 10.0)
    yaw_offset_deg: float = Field(60.0, ge=0.0, le=180.0)
    jitter_deg: float = Field(0.5, ge=0.0, le=10.0)
    jitter_m: float = Field(0.005, ge=0.0, le=1.0)
    min_clearance_m: float = Field(0.4, gt=0.0)
    min_view_depth_m: float = Field(0.3, ge=0.0)
    test_stray_m: float = Field(0.25, ge=0.0)
    test_stray_deg: float = Field(8.0, ge=0.0, le=180.0)
    max_attempts: int = Field(200, ge=1)

    @model_validator(mode="after")
    def _ranges(self):
        if not 0.0 < self.height_range[0] <= self.height_range[1]:
            raise ValueError("trajectory.height_range: need 0 < min <= max")
        if not -89.0 < self.pitch_range_deg[0] <= self.pitch_range_deg[1] < 89.0:
            raise ValueError("trajectory.pitch_range_deg: need -89 < min <= max < 89")
        return self


class OccluderConfig(Strict):
    """Dynamic occluders (not part of the static map)."""

    count: int = Field(0, ge=0, le=64)
    kinds: list[Literal["person", "box", "vehicle", "sign"]] = ["person", "box"]
    size_range: tuple[float, float] = (0.5, 1.8)
    speed_range: tuple[float, float] = (0.3, 1.2)
    motion: Literal["waypoints", "linear", "stationary"] = "waypoints"
    splits: Literal["train", "test", "both"] = "test"
    coverage_target: Optional[float] = None
    coverage_tolerance: float = Field(0.05, ge=0.0, lt=1.0)

    @model_validator(mode="after")
    def _ranges(self):
        if not 0.0 < self.size_range[0] <= self.size_range[1]:
            raise ValueError("occluders.size_range: need 0 < min <= max")
        if not 0.0 <= self.speed_range[0] <= self.speed_range[1]:
            raise ValueError("occluders.speed_range: need 0 <= min <= max")
        if self.coverage_target is not None and not 0.0 <= self.coverage_target < 1.0:
            raise ValueError(f"occluders.coverage_target must lie in [0, 1), got {self.coverage_target}")
        if not self.kinds:
            raise ValueError("occluders.kinds must not be empty")
        return self


class PathConfig(Strict):
    """Path tracing with mitsuba (``render.renderer: path``). Light levels are linear radiance
    scales; per-sequence lamp states are drawn from the dataset seed."""

    spp: int = Field(16, ge=1, le=65536)
    max_depth: int = Field(5, ge=1, le=64)
    exposure_ev: float = Field(0.0, ge=-10.0, le=10.0)
    sun_intensity: float = Field(3.0, ge=0.0, le=100.0)  # outdoor sun irradiance at noon
    sky_intensity: float = Field(1.0, ge=0.0, le=100.0)  # outdoor sky radiance scale at noon
    lamp_intensity: float = Field(60.0, ge=0.0, le=1000.0)  # indoor ceiling lamp radiance
    lamp_dimming: tuple[float, float] = (1.0, 1.0)  # per-sequence lamp factor drawn in [lo, hi]
    lamps_off_probability: float = Field(0.0, ge=0.0, le=1.0)  # per sequence, all lamps off
    window_intensity: float = Field(15.0, ge=0.0, le=100.0)  # indoor window radiance at noon

    @model_validator(mode="after")
    def _ranges(self):
        lo, hi = self.lamp_dimming
        if not 0.0 <= lo <= hi <= 1.0:
            raise ValueError(f"render.path.lamp_dimming: need 0 <= lo <= hi <= 1, got {self.lamp_dimming}")
        return self


class SensorConfig(Strict):
    """Camera realism for RGB only (labels stay exact at pixel centres); all off by default."""

    noise_std: float = Field(0.0, ge=0.0, le=0.5)  # signal-dependent Gaussian noise, linear units
    exposure_jitter_ev: float = Field(0.0, ge=0.0, le=4.0)  # per-sequence exposure offset, std in EV
    motion_blur: float = Field(0.0, ge=0.0, le=1.0)  # shutter open for this fraction of a frame interval
    motion_blur_samples: int = Field(4, ge=2, le=64)  # sub-frame renders averaged when blurring


class RenderConfig(Strict):
    renderer: str = "raster"  # an RGB backend of simscenes.renderers.registry.RGB_BACKENDS
    ambient: float = Field(0.35, ge=0.0, le=2.0)  # raster only
    mitsuba_variant: Literal["auto", "llvm_ad_rgb", "scalar_rgb", "cuda_ad_rgb"] = "auto"
    path: PathConfig = PathConfig()
    sensor: SensorConfig = SensorConfig()

    @field_validator("renderer")
    @classmethod
    def _known_renderer(cls, name: str) -> str:
        from .renderers.registry import RGB_BACKENDS

        if name not in RGB_BACKENDS:
            raise ValueError(f"unknown renderer {name!r}; use one of {sorted(RGB_BACKENDS)}")
        return name


class OutputConfig(Strict):
    """How frames are encoded on disk; every choice is lossless (float32 and 8/16-bit exact),
    so it is not part of the dataset's digest. Defaults measured in docs/RESULTS.md."""

    exr_compression: Literal["none", "rle", "zips", "zip", "piz"] = "rle"  # depth EXRs
    png_compression: int = Field(1, ge=0, le=9)  # zlib level of colour and instance PNGs (RLE strategy)


class DatasetConfig(Strict):
    """Top-level generation config. ``version`` 1 (the default, so older files keep their look and
    digests) builds procedural scenes as simscenes 0.2 did; ``version: 2`` adds ``scene.appearance``
    (surfaces with detail and a repetition knob, clutter, varied raster lights)."""

    version: int = Field(1, ge=1, le=2)
    name: str = "simscenes"
    seed: int = Field(0, ge=0)
    scene: SceneConfig = SceneConfig()
    camera: CameraConfig = CameraConfig()
    trajectory: TrajectoryConfig = TrajectoryConfig()
    occluders: OccluderConfig = OccluderConfig()
    render: RenderConfig = RenderConfig()
    output: OutputConfig = OutputConfig()

    @model_validator(mode="after")
    def _appearance(self):
        if self.version == 1 and self.scene.appearance is not None:
            raise ValueError("scene.appearance needs version: 2 (version 1 is the look of older configs)")
        if self.version >= 2 and self.scene.appearance is None:
            object.__setattr__(self.scene, "appearance", AppearanceConfig())
        return self

    def digest(self) -> str:
        """Stable hash of the resolved config (identifies a dataset's content for resume and
        sweeps); ``output`` (the lossless encoding) is left out, and so are file paths: the
        files' sha256 stand for them. Fields added later are left out while unset, so older
        datasets keep their digests."""
        d = self.model_dump(mode="json", exclude={"output"})
        if d["version"] == 1:  # version 1 configs predate the field
            del d["version"], d["scene"]["appearance"]
        for section, key, paths in (("scene", "mesh", ("path",)), ("trajectory", "from_", ("train", "test"))):
            if d[section][key] is None:
                del d[section][key]
            else:
                for p in paths:
                    del d[section][key][p]
        return digest(d)


def _format_validation(err: ValidationError, source: str, overrides=()) -> str:
    """Every bad field on one line; a field a ``--set`` gave is named by that ``--set``."""
    given = {o.split("=", 1)[0].strip(): o for o in overrides if "=" in o}
    parts = []
    for e in err.errors():
        loc = ".".join(str(p) for p in e["loc"]) or "<root>"
        by = next((o for k, o in given.items() if loc == k or loc.startswith(k + ".")), None)
        msg = " ".join(str(e["msg"]).split())
        parts.append(f"--set {by}: {msg}" if by else f"{loc}: {msg}")
    return f"invalid config ({source}): " + "; ".join(parts)


MAX_YAML_DEPTH = 32  # nesting of a config's mappings and lists
MAX_YAML_NODES = 100_000  # values of a config with every alias expanded


class _BoundedLoader(yaml.SafeLoader):
    """PyYAML's safe loader, refusing a document nested deeper than ``MAX_YAML_DEPTH`` (while it is
    composed: no recursion runs out) or larger than ``MAX_YAML_NODES`` with its aliases expanded
    (counted on the node graph, never expanded: an alias bomb costs nothing)."""

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent, index):
        self._depth += 1
        try:
            if self._depth > MAX_YAML_DEPTH:
                mark = self.peek_event().start_mark
                raise ConfigError(f"nested deeper than {MAX_YAML_DEPTH} levels at line {mark.line + 1}")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


def _expanded_size(node, memo: dict, depth: int = 0) -> int:
    """How many values ``node`` holds with its aliases expanded (memoized per node)."""
    if id(node) in memo:
        if memo[id(node)] is None:
            raise ConfigError("an alias refers to a mapping or list that holds it (a cycle)")
        return memo[id(node)]
    if depth > MAX_YAML_DEPTH:
        raise ConfigError(f"nested deeper than {MAX_YAML_DEPTH} levels (through aliases)")
    memo[id(node)] = None
    n = 1
    if isinstance(node, yaml.SequenceNode):
        n += sum(_expanded_size(c, memo, depth + 1) for c in node.value)
    elif isinstance(node, yaml.MappingNode):
        n += sum(_expanded_size(k, memo, depth + 1) + _expanded_size(v, memo, depth + 1) for k, v in node.value)
    memo[id(node)] = n
    return n


def load_yaml_text(text: str):
    """YAML text to Python values within ``MAX_YAML_DEPTH`` and ``MAX_YAML_NODES`` (a ``ConfigError``
    naming the limit), through the safe loader; ``yaml.YAMLError`` for text that is not YAML."""
    loader = _BoundedLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        if _expanded_size(node, {}) > MAX_YAML_NODES:
            raise ConfigError(f"holds more than {MAX_YAML_NODES} values once its aliases are expanded")
        return loader.construct_document(node)
    finally:
        loader.dispose()


def apply_overrides(data: dict, overrides: list[str]) -> dict:
    """Apply ``key.path=value`` overrides (values parsed as YAML) to a raw config dict."""
    data = copy.deepcopy(data)
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"--set expects key.path=value, got {item!r}")
        key, raw = item.split("=", 1)
        parts = [p for p in key.strip().split(".") if p]
        if not parts:
            raise ConfigError(f"--set: empty key in {item!r}")
        if len(parts) > MAX_YAML_DEPTH:
            raise ConfigError(f"--set {key[:60]}...: a key path deeper than {MAX_YAML_DEPTH} levels")
        node = data
        for p in parts[:-1]:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise ConfigError(f"--set {key}: {p} is not a section")
        try:
            node[parts[-1]] = load_yaml_text(raw)
        except yaml.YAMLError as err:
            raise ConfigError(f"--set {key}: value {raw!r} is not valid YAML ({str(err).splitlines()[0]})") from None
        except ConfigError as err:
            raise ConfigError(f"--set {key}: its value {err}") from None
    return data


def parse_config(model: type[BaseModel], data: Any, source: str, overrides=()) -> Any:
    """Validate raw data against ``model``; a one-line ConfigError lists every bad field (those
    that ``overrides``, the ``--set`` items applied, gave named by their ``--set``)."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"invalid config ({source}): top level must be a mapping")
    try:
        return model.model_validate(data)
    except ValidationError as err:
        raise ConfigError(_format_validation(err, source, overrides)) from None


def read_yaml(path: str | Path) -> dict:
    """Read a YAML mapping; a ``ConfigError`` naming the file when it is missing, not UTF-8 text,
    not valid YAML, empty (an empty file is no config: nothing is made from defaults by mistake),
    or not a mapping at its top level."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file not found: {path}")
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as err:
        raise ConfigError(f"config file {path} is not UTF-8 text ({err.reason} at byte {err.start})") from None
    try:
        data = load_yaml_text(text)
    except ConfigError as err:
        raise ConfigError(f"config file {path} {err}; refused") from None
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        why = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise ConfigError(f"config file {path} is not valid YAML{where}: {why}") from None
    if data is None:
        raise ConfigError(f"config file {path} is empty; write the settings to change, or `{{}}` for all defaults")
    if not isinstance(data, dict):
        raise ConfigError(f"config file {path}: its top level must be a mapping of settings, not {type(data).__name__}")
    return data


def _resolve_files(data: dict, base: Path) -> dict:
    """Mesh and trajectory paths relative to the config file's folder made absolute."""
    fix = lambda p: str((base / p).resolve()) if isinstance(p, str) and not Path(p).is_absolute() else p  # noqa: E731
    section = lambda d, key: d.get(key) if isinstance(d, dict) else None  # noqa: E731  (wrong types: the model says)
    mesh = section(section(data, "scene"), "mesh")
    if isinstance(mesh, dict) and "path" in mesh:
        mesh["path"] = fix(mesh["path"])
    given = section(section(data, "trajectory"), "from")
    if isinstance(given, dict):
        for split in ("train", "test"):
            v = given.get(split)
            given[split] = [fix(p) for p in ([v] if isinstance(v, str) else v or [])]
    return data


def load_config(path: str | Path | None, overrides: list[str] = (), seed: int | None = None) -> DatasetConfig:
    """Load a dataset config file or shipped preset (``indoor``, ``bench/room-rich``; None:
    defaults), apply overrides and an optional seed. Files the config names (meshes,
    trajectories) are found relative to the config file's folder."""
    from .resources import config_label, config_path

    if path is not None:
        path = config_path(path, "scenes")
    data = read_yaml(path) if path is not None else {}
    data = apply_overrides(data, list(overrides))
    data = _resolve_files(data, Path(path).resolve().parent if path is not None else Path.cwd())
    if seed is not None:
        data["seed"] = seed
    return parse_config(DatasetConfig, data, config_label(path), overrides)
