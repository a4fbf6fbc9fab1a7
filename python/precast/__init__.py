"""precast: volume ray casting to a stated precision, from Python.

numpy in, image and error map out. The renderer is precast's (Vulkan
compute, or its f64 CPU reference); the scene, its keys and its messages
are the scene file's and the CLI's (docs/scene-format.md)::

    import numpy as np, precast
    z, y, x = np.mgrid[-1:1:64j, -1:1:64j, -1:1:64j]
    ball = (1000 * np.exp(-4 * (x**2 + y**2 + z**2))).astype(np.float32)
    vol = precast.Volume(ball, window=(0, 1000))
    res = precast.render(vol, iso=[{"value": 500, "opacity": 1, "thickness": 1}],
                         pixel_error=1.0, size=(128, 128))
    res.save("ball.png")

Errors: a bad argument (an array of the wrong kind, an unknown key, a
value out of range) raises ``ValueError``; a file that cannot be read, a
device that cannot be used or a render that fails raises
:class:`PrecastError`. Renders release the GIL.
"""

from __future__ import annotations

import json
import os
from typing import Any, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _precast
from ._precast import PrecastError

__all__ = ["Volume", "Scene", "Renderer", "Result", "render", "devices", "PrecastError"]

try:
    from importlib.metadata import version as _version

    __version__ = _version("precast")
except Exception:  # not installed as a distribution (a source checkout)
    __version__ = "unknown"

PathLike = Union[str, "os.PathLike[str]"]

#: Keys of a scene (its tables) that ``render`` and ``Renderer`` take when
#: they are given a volume instead of a scene.
SCENE_KEYS = ("iso", "transfer", "preset", "shading", "light", "clip", "description")


class Volume:
    """A volume ready to render.

    ``Volume(array, spacing=None, window=None, bits=None, affine=None)`` takes a 3-D
    numpy array of uint8, int8, uint16, int16, int32, uint32, float32 or
    float64 (other byte orders are converted first). Axes follow the
    array's memory order, as ``.npy`` files do: a C-order array is
    ``a[z, y, x]`` (SimpleITK's ``GetArrayFromImage``), a Fortran-order one
    ``a[x, y, z]`` (nibabel's). ``spacing`` is (x, y, z) in world units.
    The array is read through its strides, once, into the renderer's 8 or
    16-bit grid (a contiguous copy is never made first).

    ``affine`` (a 4 x 4 matrix, nibabel's ``img.affine``) places the
    volume in the patient: it maps the (x, y, z) index (x the array's
    fastest axis in memory) to RAS millimetres, its columns' lengths being
    the spacing (so ``spacing`` is not given with it). Without one the
    array is RAS, centred at the origin, of ``spacing`` (default 1, 1, 1).

    ``window = (lo, hi)`` maps values onto the renderer's range (required
    for signed, float and 32-bit data; iso values and transfer tables are
    then in the array's units), ``bits`` (8 or 16) its precision. NaN
    voxels, empty arrays and arrays of another rank raise ``ValueError``.

    ``Volume.load(path, ...)`` reads a file or a DICOM folder through the
    CLI's readers (MetaImage, NRRD, NIfTI, DICOM, ``.npy``, TIFF), with its
    orientation.
    """

    def __init__(
        self,
        array: np.ndarray,
        spacing: Optional[Sequence[float]] = None,
        window: Optional[Sequence[float]] = None,
        bits: Optional[int] = None,
        affine: Optional[Any] = None,
    ) -> None:
        if not isinstance(array, np.ndarray):
            raise ValueError(f"a volume is a numpy array, got {type(array).__name__}")
        if array.dtype.byteorder not in ("=", "|") and not array.dtype.isnative:
            array = array.astype(array.dtype.newbyteorder("="))
        self._native = _precast.Volume.from_array(
            array,
            None if spacing is None else _triple(spacing, "spacing"),
            _pair(window, "window"),
            _bits(bits),
            None if affine is None else _affine(affine),
        )

    @classmethod
    def load(
        cls,
        path: PathLike,
        *,
        window: Optional[Sequence[float]] = None,
        bits: Optional[int] = None,
        frame: Optional[int] = None,
        series: Union[int, str, None] = None,
        spacing: Optional[Sequence[float]] = None,
        crop: Optional[Mapping[str, Sequence[int]]] = None,
        host_memory_budget: Union[int, str, None] = None,
    ) -> "Volume":
        """Reads ``path`` as a scene's ``[volume]`` table of kind "file"
        would (the keys are that table's: docs/scene-format.md)."""
        keys = dict(
            window=window,
            bits=bits,
            frame=frame,
            series=series,
            spacing=spacing,
            crop=crop,
            host_memory_budget=host_memory_budget,
        )
        keys = {k: v for k, v in keys.items() if v is not None}
        vol = cls.__new__(cls)
        vol._native = _precast.Volume.load(os.fspath(path), **keys)
        return vol

    @property
    def dims(self) -> Tuple[int, int, int]:
        """Voxels along x, y and z."""
        return tuple(self._native.dims)

    @property
    def spacing(self) -> Tuple[float, float, float]:
        """World distance between voxel centres along x, y and z."""
        return tuple(self._native.spacing)

    @property
    def bits(self) -> int:
        """The renderer's precision, 8 or 16 bits."""
        return self._native.bits

    @property
    def orientation(self) -> str:
        """The axes' patient orientation code ("RAS" for an array)."""
        return self._native.orientation

    def __repr__(self) -> str:
        d = self.dims
        return f"Volume({d[0]}x{d[1]}x{d[2]}, {self.bits}-bit, {self.orientation})"


class Scene:
    """A scene: a volume, a camera, the classification and shading, and the
    default render options.

    ``Scene.load(path)`` reads a scene file. ``Scene(volume, iso=[...], ...)``
    builds one from keywords named as the scene file's tables (``iso``,
    ``transfer``, ``shading``, ``light``, ``clip``, ``camera``, ``render``);
    ``preset="ct-bone"`` stands for ``transfer={"builtin": "ct-bone"}``, and
    without a camera the scene looks at the patient's front
    (``camera={"view": "anterior"}``). ``volume`` is a :class:`Volume`, a
    path, or a ``[volume]`` table as a dict. ``Scene.from_dict(d)`` takes the
    whole scene file as a dict. Unknown keys and bad values raise
    ``ValueError`` with the scene file's message.
    """

    def __init__(
        self,
        volume: Union[Volume, PathLike, Mapping[str, Any]],
        *,
        iso: Optional[Sequence[Mapping[str, Any]]] = None,
        transfer: Optional[Mapping[str, Any]] = None,
        preset: Optional[str] = None,
        camera: Optional[Mapping[str, Any]] = None,
        shading: Optional[Mapping[str, Any]] = None,
        light: Optional[Sequence[Mapping[str, Any]]] = None,
        clip: Optional[Mapping[str, Any]] = None,
        render: Optional[Mapping[str, Any]] = None,
        description: Optional[str] = None,
        base: Optional[PathLike] = None,
    ) -> None:
        if preset is not None:
            if transfer is not None:
                raise ValueError("give preset or transfer, not both")
            transfer = {"builtin": preset}
        tree: dict = {"camera": dict(camera) if camera is not None else {"view": "anterior"}}
        for key, value in (
            ("iso", iso),
            ("transfer", transfer),
            ("shading", shading),
            ("light", light),
            ("clip", clip),
            ("render", render),
            ("description", description),
        ):
            if value is not None:
                tree[key] = value
        native_volume = None
        if isinstance(volume, Volume):
            native_volume = volume._native
        elif isinstance(volume, Mapping):
            tree["volume"] = dict(volume)
        elif isinstance(volume, (str, os.PathLike)):
            native_volume = Volume.load(volume)._native
        else:
            raise ValueError(
                f"volume must be a precast.Volume, a path or a [volume] table, got {type(volume).__name__}"
            )
        self._native = _precast.Scene.from_dict(
            tree, native_volume, None if base is None else os.fspath(base)
        )
        self._tree, self._base = tree, base

    @classmethod
    def load(cls, path: PathLike) -> "Scene":
        """Reads a scene file (TOML), as ``precast render`` does."""
        sc = cls.__new__(cls)
        sc._native = _precast.Scene.load(os.fspath(path))
        sc._tree, sc._base = None, None
        sc._path = os.fspath(path)
        return sc

    def replace(self, **tables: Any) -> "Scene":
        """This scene with some of its tables replaced, on the same volume
        (shared, not read again): ``iso``, ``transfer``, ``preset`` (for
        ``transfer={"builtin": ...}``), ``shading``, ``light``, ``clip``,
        ``camera``, ``render``; a table given as None is removed. What
        :meth:`Renderer.update` renders with."""
        known = ("iso", "transfer", "preset", "shading", "light", "clip", "camera", "render")
        unknown = sorted(set(tables) - set(known))
        if unknown:
            raise ValueError(f"replace takes the tables {', '.join(known)}; not {', '.join(unknown)}")
        if "preset" in tables:
            if "transfer" in tables:
                raise ValueError("give preset or transfer, not both")
            preset = tables.pop("preset")
            tables["transfer"] = None if preset is None else {"builtin": preset}
        tree = dict(self._source_tree())
        tree.pop("volume", None)
        for key, value in tables.items():
            if value is None:
                tree.pop(key, None)
            else:
                tree[key] = value
        sc = Scene.__new__(Scene)
        base = self._base if self._tree is not None else os.path.dirname(self._path) or "."
        sc._native = _precast.Scene.from_dict(
            tree, self._native.volume(), None if base is None else os.fspath(base)
        )
        sc._tree, sc._base = tree, base
        return sc

    def _source_tree(self) -> Mapping[str, Any]:
        if self._tree is not None:
            return self._tree
        try:
            import tomllib
        except ImportError:  # Python < 3.11
            try:
                import tomli as tomllib  # type: ignore[no-redef]
            except ImportError:
                raise PrecastError("Scene.replace on a scene file needs tomllib (Python 3.11) or tomli") from None
        with open(self._path, "rb") as f:
            return tomllib.load(f)

    @classmethod
    def from_dict(cls, tree: Mapping[str, Any], base: Optional[PathLike] = None) -> "Scene":
        """A scene from a dict with the scene file's structure (``volume``,
        ``camera``, ``iso``, ...); relative paths from ``base`` (default: the
        working directory)."""
        sc = cls.__new__(cls)
        sc._native = _precast.Scene.from_dict(tree, None, None if base is None else os.fspath(base))
        sc._tree, sc._base = dict(tree), base
        return sc

    @property
    def render_options(self) -> dict:
        """The scene's render options: its ``[render]`` table, every key."""
        return json.loads(self._native.render_json())

    @property
    def dims(self) -> Tuple[int, int, int]:
        """The volume's voxels along x, y and z."""
        return tuple(self._native.dims)

    def __repr__(self) -> str:
        return f"Scene({os.fspath(self._native.path)!r}, volume {'x'.join(map(str, self.dims))})"


class Result:
    """One render: its planes as numpy arrays and its statistics.

    - ``image``: float32 intensity on the 0..255 gray scale, H x W; for a
      colour render H x W x 4, the R, G, B intensities and alpha = 1 -
      transmittance;
    - ``intensity``: H x W intensity (a colour render's Rec. 709 luma);
    - ``transmittance``, ``depth``: H x W (depth in world units from the
      eye, inf where the opacity never passes 1/2);
    - ``error_map``: the per-pixel mode's error per pixel, its a posteriori
      estimate where the render made one (``estimate=True`` or refinement),
      else its a priori bound; ``error_bound`` and ``error_estimate`` apart;
      None outside the per-pixel mode;
    - ``stats``: ``precast render --json``'s dict (samples, pass times in ms,
      bound summary, ...) plus ``attribute_passes``, the renderer's count.

    ``save(path)`` writes it as ``precast render -o path`` does (PNG, 16-bit
    with ``png16=True``, gray + alpha with ``alpha=True``, or OpenEXR for a
    ``.exr`` name); in Jupyter a result shows as its PNG.
    """

    def __init__(self, native: Any) -> None:
        self._native = native
        self._stats: Optional[dict] = None

    @property
    def image(self) -> np.ndarray:
        rgba = self._native.rgba()
        return self._native.image() if rgba is None else rgba

    @property
    def intensity(self) -> np.ndarray:
        return self._native.image()

    @property
    def transmittance(self) -> np.ndarray:
        return self._native.transmittance()

    @property
    def depth(self) -> np.ndarray:
        return self._native.depth()

    @property
    def error_map(self) -> Optional[np.ndarray]:
        est = self._native.error_estimate()
        return self._native.error_bound() if est is None else est

    @property
    def error_bound(self) -> Optional[np.ndarray]:
        return self._native.error_bound()

    @property
    def error_estimate(self) -> Optional[np.ndarray]:
        return self._native.error_estimate()

    @property
    def stats(self) -> dict:
        if self._stats is None:
            self._stats = json.loads(self._native.stats_json())
        return self._stats

    def save(self, path: PathLike, png16: bool = False, alpha: bool = False) -> None:
        """Writes the image as ``precast render -o path`` does."""
        self._native.save(os.fspath(path), bool(png16), bool(alpha))

    def png(self, png16: bool = False) -> bytes:
        """The PNG that ``save`` writes (without ``alpha``), as bytes."""
        return self._native.png(bool(png16))

    def _repr_png_(self) -> bytes:
        return self._native.png(False)

    def __repr__(self) -> str:
        s = self.stats
        return f"Result({s['method']} {s['width']}x{s['height']} on {s['device']}, {s['samples']} samples)"


class Renderer:
    """A renderer of one scene on one backend, keeping its device state.

    ``Renderer(scene_or_volume, backend="gpu", device=None)``: ``backend``
    is "gpu" (Vulkan; Mesa lavapipe without a GPU) or "cpu" (the f64
    reference); ``device`` a Vulkan device index or name substring
    (``precast info`` lists them); ``validate=True`` turns the Vulkan
    validation layer on, and a render it objects to raises. Given a volume
    (or a path), the keywords of :class:`Scene` (``iso=...``,
    ``preset=...``) build the scene.

    A camera move on the same renderer reuses the attribute pass, as the
    viewer's frames do (``result.stats["attribute_passes"]`` counts them).
    """

    def __init__(
        self,
        scene_or_volume: Union[Scene, Volume, PathLike],
        backend: str = "gpu",
        device: Union[int, str, None] = None,
        *,
        validate: bool = False,
        **scene: Any,
    ) -> None:
        self.scene = _scene_of(scene_or_volume, scene)
        self._native = _precast.Renderer(
            self.scene._native, backend, None if device is None else str(device), bool(validate)
        )

    def render(
        self,
        camera: Optional[Mapping[str, Any]] = None,
        *,
        view: Optional[str] = None,
        size: Union[int, Sequence[int], None] = None,
        **options: Any,
    ) -> Result:
        """Renders one image.

        ``camera`` is a ``[camera]`` table (``eye``, ``target``, ``up``,
        ``projection``, ``height``/``fov``, ``space``; or ``view``), the
        scene's camera when None; ``view="anterior"`` (posterior, left,
        right, superior, inferior) frames the patient from that side.
        ``size`` is (W, H) or N. The other keywords are ``[render]`` keys
        over the scene's own: ``method`` ("rsc", "scr", "adaptive"),
        ``blend`` ("composite", "mip", "minip", "average"), ``step``,
        ``eb``, ``bits``, ``pixel_error`` (every pixel within E gray
        levels), ``refine``, ``estimate``, ``ert_residual``,
        ``tau_sigma_format``, ...; what is not given is the scene's, as
        with the CLI's flags. ``pixel_error``, ``eb`` or ``bits`` without a
        ``method`` mean the adaptive method, the one they are for; a
        projection (``blend="mip"``, ...) without either projects with
        R(SC) on a scene made for the adaptive method.
        """
        if view is not None:
            if camera is not None:
                raise ValueError("give camera or view, not both")
            camera = {"view": view}
        if size is not None:
            options["width"], options["height"] = _size(size)
        # The adaptive method's own keys name their method.
        if "method" not in options and any(
            options.get(k) is not None for k in ("pixel_error", "eb", "bits")
        ):
            options["method"] = "adaptive"
        native = self._native.render(camera, **options)
        return Result(native)

    def update(self, **tables: Any) -> None:
        """Renders from now on the scene with some tables replaced
        (:meth:`Scene.replace`: ``iso``, ``transfer``, ``preset``,
        ``shading``, ``light``, ``clip``, ``camera``, ``render``), keeping
        the device, the uploaded volume and the pipelines: a new iso value
        costs one attribute pass, not a new renderer (a Jupyter slider)."""
        scene = self.scene.replace(**tables)
        self._native.set_scene(scene._native)
        self.scene = scene

    @property
    def attribute_passes(self) -> int:
        """How many times the attribute pass has run on this renderer."""
        return self._native.attribute_passes

    @property
    def validation_errors(self) -> int:
        """Vulkan validation errors so far (0 without the layer)."""
        return self._native.validation_errors

    @property
    def validation_enabled(self) -> bool:
        return self._native.validation_enabled

    @property
    def device(self) -> str:
        """The device's name ("cpu" for the CPU reference)."""
        return self._native.device


def devices() -> list:
    """Every Vulkan device, as ``precast info`` lists them: dicts of
    ``index`` (what ``device=`` takes), ``name``, ``kind``, ``api_version``,
    ``driver``, ``usable`` and ``reason`` (why not, for an unusable one)."""
    keys = ("index", "name", "kind", "api_version", "driver", "usable", "reason")
    return [dict(zip(keys, d)) for d in _precast.devices()]


def render(
    scene_or_volume: Union[Scene, Volume, PathLike],
    camera: Optional[Mapping[str, Any]] = None,
    *,
    backend: str = "gpu",
    device: Union[int, str, None] = None,
    validate: bool = False,
    **keys: Any,
) -> Result:
    """One render in one call: ``Renderer(scene_or_volume, ...).render(...)``.

    ``scene_or_volume`` is a :class:`Scene`, a :class:`Volume`, or a path
    (a ``.toml`` scene file, else a volume file or DICOM folder). Keywords of
    :class:`Scene` (``iso``, ``preset``, ...) build the scene of a volume;
    the rest are :meth:`Renderer.render`'s.
    """
    scene = {k: keys.pop(k) for k in SCENE_KEYS if k in keys}
    r = Renderer(scene_or_volume, backend, device, validate=validate, **scene)
    return r.render(camera, **keys)


def _scene_of(what: Union[Scene, Volume, PathLike], keys: Mapping[str, Any]) -> Scene:
    if isinstance(what, Scene):
        if keys:
            raise ValueError(
                f"scene keys {sorted(keys)} are for a volume: this is a whole scene already"
            )
        return what
    if isinstance(what, (str, os.PathLike)) and os.fspath(what).lower().endswith(".toml"):
        if keys:
            raise ValueError(f"scene keys {sorted(keys)} are for a volume, not a scene file")
        return Scene.load(what)
    if isinstance(what, (Volume, str, os.PathLike)):
        return Scene(what, **keys)
    raise ValueError(
        f"expected a precast.Scene, a precast.Volume or a path, got {type(what).__name__}"
    )


def _size(size: Union[int, Sequence[int]]) -> Tuple[int, int]:
    if isinstance(size, (int, np.integer)) and not isinstance(size, bool):
        return int(size), int(size)
    try:
        w, h = size  # type: ignore[misc]
    except (TypeError, ValueError):
        raise ValueError(f"size must be (width, height) or one edge, got {size!r}") from None
    if not all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in (w, h)):
        raise ValueError(f"size must be whole numbers, got {size!r}")
    return int(w), int(h)


def _triple(v: Sequence[float], name: str) -> Tuple[float, float, float]:
    try:
        x, y, z = (float(c) for c in v)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be three numbers (x, y, z), got {v!r}") from None
    return x, y, z


def _pair(v: Optional[Sequence[float]], name: str) -> Optional[Tuple[float, float]]:
    if v is None:
        return None
    try:
        lo, hi = (float(c) for c in v)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be two numbers (lo, hi), got {v!r}") from None
    return lo, hi


def _affine(m: Any) -> list:
    try:
        a = np.asarray(m, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"affine must be a 4 x 4 matrix of numbers, got {m!r}") from None
    if a.shape != (4, 4):
        raise ValueError(f"affine must be a 4 x 4 matrix, got shape {a.shape}")
    return a.tolist()


def _bits(b: Optional[int]) -> Optional[int]:
    if b is None:
        return None
    if isinstance(b, bool) or not isinstance(b, (int, np.integer)) or not 0 <= b <= 255:
        raise ValueError(f"bits must be 8 or 16, got {b!r}")
    return int(b)
