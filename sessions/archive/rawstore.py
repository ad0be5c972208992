"""Raw frames of a run in Zarr (v3): one chunk per frame per camera, lossless compression chosen by measurement.

Layout of ``<run>/raw.zarr``::

    raw/cam0, raw/cam1   (n_slots, H, W) uint8|uint16, chunks (1, H, W)   — every frame (raw mode) or every
                                                                             ``decimate``-th frame (dots mode)
    dots                 (n_frames, n_cams, rows, cols, 2) float32 px, chunks (1, …) — indexed dot centroids
                                                                             (dots mode; NaN = not measured)

Arrays are pre-sized for the planned frame count; a slot that was never written reads as the fill value and is
not counted — the run's journal says which frames are complete (:mod:`.journal`).  Chunks are independent files,
so a crash can at worst leave one torn chunk of a frame that was never journaled.

Codec choice (:func:`measure_codecs`, numbers in the issue report): the virtual flume's 2048×1536 dot frames
with σ = 2 DN sensor noise compress only ≈ 1.6-1.75× losslessly (the noise floor is incompressible), so speed
decides: Blosc-LZ4 with bit-shuffle gives 1.6× at ≈ 1 GB/s per core, zstd-3 1.76× at ≈ 0.15 GB/s.
:data:`DEFAULT_CODEC` is the fastest codec whose ratio is within 10 % of the best measured one.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

CODECS: dict[str, dict[str, Any]] = {
    "blosc-lz4-bitshuffle": {"cname": "lz4", "clevel": 5, "shuffle": "bitshuffle"},
    "blosc-zstd1-bitshuffle": {"cname": "zstd", "clevel": 1, "shuffle": "bitshuffle"},
    "blosc-zstd3-bitshuffle": {"cname": "zstd", "clevel": 3, "shuffle": "bitshuffle"},
    "blosc-lz4-noshuffle": {"cname": "lz4", "clevel": 5, "shuffle": "noshuffle"},
    "zstd1": {"zstd": 1},
    "zstd3": {"zstd": 3},
}
DEFAULT_CODEC = "blosc-lz4-bitshuffle"


def _zarr_codec(name: str) -> Any:
    from zarr.codecs import BloscCodec, ZstdCodec

    spec = CODECS[name]
    if "zstd" in spec:
        return ZstdCodec(level=spec["zstd"])
    return BloscCodec(cname=spec["cname"], clevel=spec["clevel"], shuffle=spec["shuffle"])


def _numcodec(name: str, itemsize: int) -> Any:
    import numcodecs

    spec = CODECS[name]
    if "zstd" in spec:
        return numcodecs.Zstd(level=spec["zstd"])
    shuffle = {"bitshuffle": numcodecs.Blosc.BITSHUFFLE, "noshuffle": numcodecs.Blosc.NOSHUFFLE}[spec["shuffle"]]
    return numcodecs.Blosc(spec["cname"], spec["clevel"], shuffle, typesize=itemsize)


def measure_codecs(image: NDArray[Any], repeats: int = 3) -> list[dict[str, float | str]]:
    """Compression ratio and single-thread encode/decode rates (MB/s of raw data) of every codec on ``image``."""
    import numcodecs

    numcodecs.blosc.set_nthreads(1)
    out: list[dict[str, float | str]] = []
    img = np.ascontiguousarray(image)
    for name in CODECS:
        c = _numcodec(name, img.dtype.itemsize)
        t0 = time.perf_counter()
        for _ in range(repeats):
            enc = c.encode(img)
        t_enc = (time.perf_counter() - t0) / repeats
        t0 = time.perf_counter()
        dec = np.frombuffer(c.decode(enc), img.dtype).reshape(img.shape)
        t_dec = time.perf_counter() - t0
        if not np.array_equal(dec, img):
            raise AssertionError(f"codec {name} is not lossless")
        out.append(
            {
                "codec": name,
                "ratio": img.nbytes / len(enc),
                "encode_mb_s": img.nbytes / t_enc / 1e6,
                "decode_mb_s": img.nbytes / t_dec / 1e6,
            }
        )
    return out


@dataclass
class RawLayout:
    cameras: int
    height: int
    width: int
    dtype: str
    frames: int  # planned frames
    decimate: int = 1  # raw frames kept every ``decimate`` frames (1 = raw mode)
    grid: tuple[int, int] | None = None  # rows, cols of the dots array (dots mode)


class RawWriter:
    """Write frames of one run into ``<path>`` (a Zarr v3 group)."""

    def __init__(
        self, path: str | Path, layout: RawLayout, codec: str = DEFAULT_CODEC, attrs: dict[str, Any] | None = None
    ) -> None:
        import zarr

        self.path = Path(path)
        self.layout = layout
        self.codec = codec
        g = zarr.open_group(store=str(self.path), mode="w", zarr_format=3)
        g.attrs.update(
            {
                "codec": codec,
                "decimate": layout.decimate,
                "frames_planned": layout.frames,
                "pixel_origin": "top-left, pixel centres at integer coordinates",
                **(attrs or {}),
            }
        )
        slots = (layout.frames + layout.decimate - 1) // layout.decimate
        shape = (max(slots, 1), layout.height, layout.width)
        self.cams = [
            g.create_array(
                f"raw/cam{k}",
                shape=shape,
                chunks=(1, layout.height, layout.width),
                dtype=layout.dtype,
                compressors=[_zarr_codec(codec)],
                fill_value=0,
            )
            for k in range(layout.cameras)
        ]
        self.dots = None
        # Chunks are encoded here and written as files (zarr's own per-chunk write path costs ≈ 25 ms a
        # 3 MB frame; this is the same bytes → blosc pipeline the arrays declare, readable by zarr).
        self._dtype = np.dtype(layout.dtype)
        self._enc = _numcodec(codec, self._dtype.itemsize)
        self._dirs: set[Path] = set()  # folders of the store made (or found) by this writer
        self._zstd = _numcodec("zstd1", 4)
        if layout.grid is not None:
            r, c = layout.grid
            self.dots = g.create_array(
                "dots",
                shape=(max(layout.frames, 1), layout.cameras, r, c, 2),
                chunks=(1, layout.cameras, r, c, 2),
                dtype="float32",
                compressors=[_zarr_codec("zstd1")],
                fill_value=np.nan,
            )

    def keeps_raw(self, frame: int) -> bool:
        return frame % self.layout.decimate == 0

    def write_frame(self, frame: int, images: list[NDArray[Any]]) -> int:
        """Store the raw images of ``frame`` (if this frame keeps raw); returns bytes of raw data written."""
        if frame >= self.layout.frames:
            raise IndexError(f"frame {frame} beyond the planned {self.layout.frames} frames")
        if not self.keeps_raw(frame):
            return 0
        slot = frame // self.layout.decimate
        for k, img in enumerate(images):
            if img.shape != (self.layout.height, self.layout.width) or img.dtype != self._dtype:
                raise ValueError(
                    f"camera {k} frame {frame}: {img.shape} {img.dtype}, expected "
                    f"{(self.layout.height, self.layout.width)} {self._dtype}"
                )
            self._put(f"raw/cam{k}/c/{slot}/0/0", self._enc.encode(np.ascontiguousarray(img)))
        return sum(int(i.nbytes) for i in images)

    def _mkdirs(self, folder: Path) -> None:
        """Make ``folder`` and the parents this writer has not made yet: one mkdir a new level (each frame's chunk
        is a folder of its own), instead of pathlib's failed tries from the leaf up (a fifth of the dots store)."""
        missing = []
        while folder not in self._dirs and folder != self.path:
            missing.append(folder)
            folder = folder.parent
        for f in reversed(missing):
            f.mkdir(exist_ok=True)
            self._dirs.add(f)

    def _put(self, key: str, data: bytes) -> None:
        """Write one encoded chunk straight into the store (temporary name, then rename: never torn)."""
        target = self.path / key
        self._mkdirs(target.parent)
        tmp = target.with_name(f".{target.name}.tmp")
        with open(tmp, "wb") as fh:
            fh.write(data)
        tmp.replace(target)

    def write_dots(self, frame: int, uv: NDArray[np.float64]) -> None:
        """Indexed centroids (n_cams, rows, cols, 2) px of ``frame``."""
        if self.dots is not None:
            r, c = self.layout.grid or (0, 0)
            data = np.ascontiguousarray(uv, dtype="<f4").reshape(self.layout.cameras, r, c, 2)
            self._put(f"dots/c/{frame}/0/0/0/0", self._zstd.encode(data.tobytes()))


class RawReader:
    """Read a run's raw frames back (raw mode: slot = frame; dots mode: slot = frame // decimate)."""

    def __init__(self, path: str | Path) -> None:
        import zarr

        self.group = zarr.open_group(store=str(path), mode="r")
        attrs: dict[str, Any] = dict(self.group.attrs)
        self.decimate = int(attrs.get("decimate", 1))
        self.codec = str(attrs.get("codec", ""))
        raw: Any = self.group["raw"]
        self.cams: list[Any] = [raw[f"cam{k}"] for k in range(len(list(raw.array_keys())))]
        self.dots: Any = self.group["dots"] if "dots" in self.group else None

    def frame(self, frame: int) -> list[NDArray[Any]]:
        if frame % self.decimate:
            raise IndexError(f"frame {frame} has no raw images (raw kept every {self.decimate} frames)")
        return [np.asarray(a[frame // self.decimate]) for a in self.cams]

    def dots_of(self, frame: int) -> NDArray[np.float32]:
        if self.dots is None:
            raise IndexError("this run has no dots array (raw mode)")
        return np.asarray(self.dots[frame])

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(self.cams[0].shape)


def stored_bytes(path: str | Path) -> int:
    """Bytes on disk under ``path``."""
    return sum(p.stat().st_size for p in Path(path).rglob("*") if p.is_file())
