"""The synthetic motion-blur data set of the paper (§3.4), over BSDS500 or procedural scenes.

Each item is made from its own random stream, seeded by ``(seed, split, index)`` only, so it is
the same on every run, in every DataLoader worker and in any order. Steps per item:

1. the sharp image and its edge target (a BSDS500 patch or whole image, or a dead-leaves scene);
2. an IMU draw (:func:`imuedge.imu.simulate_trace`): exact and measured traces;
3. ``blurred = homography_blur(sharp, H_exact) + N(0, noise_std²)``, clipped to [0, 1];
4. ``kernel_true`` from the exact trace and ``kernel`` (the estimate the network gets) from the
   measured one, both for the image centre;
5. the measured log continued around the exposure (:func:`imuedge.imu.extend_measured_log`,
   from a fifth stream), so that a delay search can read it: with ``kernel_source="recovered"``
   the kernel comes from the delay that :func:`imuedge.delay.estimate_delay` finds in the
   blurred image (the whole image, before any crop) instead of the measured exposure window.

A draw whose kernel leaves the ``kernel_size`` support is redrawn from the same stream (the
count is in ``redraws``), so the distribution is that of the simulator conditioned on fitting.

Two training-split options (validation and test items are never changed by them):

* ``crop_size``: a random ``crop_size²`` window of the blurred patch (from a fourth stream), with
  the kernels of the window's centre. Blurring first and cropping after gives the window true
  borders: content from outside it is blurred in, as in a photo.
* ``recenter_kernel``: the estimated kernel is shifted (bilinear, sub-pixel) so that its
  centroid is the true kernel's, as Nan & Ji do when they make training data. The clock delay
  moves the estimate's centroid by pixels; without this the sharp target sits at an offset the
  network cannot know, and the image loss teaches it to blur. At test time the output comes out
  shifted instead, and the evaluation aligns it.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from pathlib import Path
from types import SimpleNamespace

import cv2
import numpy as np
import torch
from scipy import ndimage
from torch.utils.data import Dataset

from imuedge._checks import check_choice, check_int, check_odd_size
from imuedge.blur import homography_blur
from imuedge.data import bsds
from imuedge.data.deadleaves import dead_leaves
from imuedge.data.patches import LONG_SIDE, PATCH, PATCHES_PER_IMAGE, SHORT_SIDE, patch_location
from imuedge.geometry import imu_to_homographies, pinhole_intrinsics
from imuedge.imu.presets import load_preset
from imuedge.imu.simulator import IMUConfig, delay_search_radius, extend_measured_log, simulate_trace
from imuedge.io import atomic_path
from imuedge.kernels import kernel_centroid, kernel_from_homographies

SOURCES = ("bsds500", "deadleaves")
# Not "true": Hydra would read it as a boolean. mean_delay and oracle_delay are labelled oracles.
KERNEL_SOURCES = ("estimated", "recovered", "mean_delay", "oracle_delay", "exact")
_SPLIT_CODES = {"train": 0, "val": 1, "test": 2}
DEADLEAVES_LENGTHS = {"train": 4096, "val": 32, "test": 64}
CACHE_VERSION = 2  # bump when the generation of an item changes (2: the measured log)
DELAY_CACHE_VERSION = 1  # bump when imuedge.delay.estimate_delay's answer for the same options changes


def _digest(config: dict) -> str:
    # A cache folder's key: the settings an entry depends on, in a stable order.
    return hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest()[:16]


def _delay_record(recovered: object) -> dict:
    # What the delay cache keeps of a recovery, as plain floats (the same on writing and on reading).
    return {
        "delay": float(recovered.delay),
        "interval": [float(v) for v in recovered.interval],
        "observable": bool(recovered.observable),
    }


def _fill(missing: list[int], make, description: str, progress: bool) -> int:
    # Make every missing entry of a cache, with a progress bar; returns how many were made.
    if progress:
        from rich.progress import track

        missing_iter = track(missing, description=description)
    else:
        missing_iter = missing
    for index in missing_iter:
        make(index)
    return len(missing)


def _as_imu_config(imu: IMUConfig | Mapping | str) -> IMUConfig:
    if isinstance(imu, IMUConfig):
        return imu
    if isinstance(imu, str):
        return load_preset(imu)
    if isinstance(imu, Mapping):
        return IMUConfig.from_dict(dict(imu))
    raise TypeError(f"imu must be an IMUConfig, a mapping or a preset name, got {type(imu).__name__}")


def recenter_kernel(kernel: torch.Tensor, reference: torch.Tensor) -> torch.Tensor:
    """``kernel (1, k, k)`` shifted (bilinear, sub-pixel) so that its centroid is ``reference``'s.

    Mass moved out of the support is dropped and the kernel renormalised to sum 1.
    """
    dx, dy = (kernel_centroid(reference[0].double()) - kernel_centroid(kernel[0].double())).tolist()
    moved = ndimage.shift(kernel[0].double().numpy(), (dy, dx), order=1, mode="constant", cval=0.0)
    moved = np.clip(moved, 0, None)
    total = moved.sum()
    if not total > 0:
        return kernel
    return torch.from_numpy(moved / total).to(kernel.dtype)[None]


class SyntheticBlurDataset(Dataset):
    """Blurred / sharp / kernel / edge items for training and evaluation.

    Args:
        source: ``"deadleaves"`` (embedded, no download) or ``"bsds500"``.
        split: ``"train"``, ``"val"`` or ``"test"``.
        root: BSDS500 root (default ``../shared/BSDS500`` or ``$IMUEDGE_BSDS500``).
        imu: an :class:`~imuedge.imu.IMUConfig`, its fields as a mapping, or a preset name
            (``"paper"``, ``"handshake"``).
        error_level: sensor-error level k (1, 2, 3 in the paper).
        seed: base seed of every item.
        kernel_size: odd kernel support. num_poses: poses per exposure.
        noise_std: std of the Gaussian image noise added to the blurred image.
        channels: 1 (luminance, the network's input) or 3 (RGB).
        edge_rule: how BSDS500 annotators become the target (:func:`imuedge.data.bsds.edge_target`).
        image_size: dead-leaves scene size (BSDS500 training patches are always 256).
        length: number of dead-leaves items (default 4096 / 32 / 64 for train / val / test).
        cache_dir: if set, items are stored there once generated and read back afterwards.
        max_redraws: IMU draws tried per item before giving up.
        crop_size: training split only: crop a random window of this size after blurring
            (module docstring); ``None`` keeps the whole patch or scene.
        recenter_kernel: training split only: move the estimated kernel's centroid onto the true
            kernel's (module docstring).
        kernel_source: which kernel ``kernel`` (the network's input) holds on every split:
            ``"estimated"`` (from the erroneous IMU trace, the real task) or ``"exact"`` (the true
            kernel: an oracle, the upper bound of a method without kernel error) or
            ``"recovered"`` (the measured log at the delay recovered from the blurred image); two
            oracles of the delay alone: ``"mean_delay"`` (the measured log at the delay
            distribution's mean, a calibrated mean offset) and ``"oracle_delay"`` (at the true
            delay: only the sensor noise is left). The blurred images are the same for all five.
        delay_estimator: options of :func:`imuedge.delay.estimate_delay` for
            ``kernel_source="recovered"`` (default ``search`` ``±delay_search_radius``, the
            widest delay the simulator draws, symmetric about zero).
        delay_cache_dir: ``kernel_source="recovered"`` only: each item's recovered delay is stored
            there once (a small JSON file per item, in a folder keyed by every setting an item
            depends on) and read back afterwards, so that the delay search (≈ 0.3 s of a BSDS500
            training patch's 0.35 s) runs once per item across runs, not at every epoch and run;
            the kernel is re-rendered at the stored delay (the same kernel, bit for bit).
            :meth:`fill_delay_cache` computes a set of items ahead.

    Items (dicts of tensors unless said): ``sharp``, ``blurred`` ``(C, H, W)``; ``kernel``,
    ``kernel_true`` ``(1, k, k)``; ``edges`` ``(1, H, W)`` in [0, 1]; the exact and measured
    traces ``timestamps (T,)`` float64, ``gyro``, ``accel``, ``gyro_measured``, ``accel_measured``
    ``(T, 3)``, ``exposure``, ``exposure_measured`` ``(2,)`` float64, ``delay``; the measured log
    around them ``log_timestamps (L,)`` float64, ``log_gyro``, ``log_accel (L, 3)``; with
    ``kernel_source="recovered"`` also ``delay_recovered``, ``delay_interval (2,)`` float64 and
    ``delay_observable`` (bool tensor); ``intrinsics
    (3, 3)``, ``depth``, ``noise_std``; and ``index``, ``redraws``, ``crop`` (row, col of a
    training patch, else 0, 0), ``transposed`` (portrait image turned), ``image_id`` (str).
    BSDS500 validation and test items are whole images in their own orientation (481 × 321 or
    321 × 481), so batch them one at a time.
    """

    def __init__(
        self,
        source: str = "deadleaves",
        split: str = "train",
        root: str | Path | None = None,
        imu: IMUConfig | Mapping | str = "handshake",
        error_level: float = 1.0,
        seed: int = 0,
        kernel_size: int = 129,
        num_poses: int = 30,
        noise_std: float = 0.01,
        channels: int = 1,
        edge_rule: str = "mean",
        image_size: int = 128,
        length: int | None = None,
        cache_dir: str | Path | None = None,
        max_redraws: int = 50,
        crop_size: int | None = None,
        recenter_kernel: bool = False,
        kernel_source: str = "estimated",
        delay_estimator: Mapping | None = None,
        delay_cache_dir: str | Path | None = None,
    ):
        check_choice("source", source, SOURCES)
        check_choice("kernel_source", kernel_source, KERNEL_SOURCES)
        check_choice("split", split, tuple(_SPLIT_CODES))
        check_choice("edge_rule", edge_rule, bsds.EDGE_RULES)
        if channels not in (1, 3):
            raise ValueError(f"channels must be 1 or 3, got {channels}")
        if not error_level > 0:
            raise ValueError(f"error_level must be > 0, got {error_level}")
        if noise_std < 0:
            raise ValueError(f"noise_std must be >= 0, got {noise_std}")
        check_odd_size("kernel_size", kernel_size)
        check_int("num_poses", num_poses, 2)
        check_int("max_redraws", max_redraws, 1)
        self.source, self.split, self.seed = source, split, int(seed)
        self.imu = _as_imu_config(imu)
        self.error_level = float(error_level)
        self.kernel_size, self.num_poses = kernel_size, num_poses
        self.noise_std, self.channels, self.edge_rule = float(noise_std), channels, edge_rule
        self.image_size, self.max_redraws = int(image_size), max_redraws
        if crop_size is not None:
            check_int("crop_size", crop_size, 8)
            full = PATCH if source == "bsds500" else self.image_size
            if crop_size > full:
                raise ValueError(f"crop_size must be at most the training image size {full}, got {crop_size}")
        self.crop_size = None if crop_size is None or split != "train" else int(crop_size)
        self.recenter_kernel = bool(recenter_kernel) and split == "train"
        self.kernel_source = kernel_source
        radius = delay_search_radius(self.imu, self.error_level)
        self.delay_estimator = {"search": (-radius, radius), **dict(delay_estimator or {})}
        self.delay_estimator["search"] = tuple(float(v) for v in self.delay_estimator["search"])
        if kernel_source == "recovered":
            from imuedge.delay import estimate_delay_options

            estimate_delay_options(self.delay_estimator)  # unknown or bad options fail here, not per item
            low, high = self.delay_estimator["search"]
            if low < -radius - 1e-12 or high > radius + 1e-12:
                raise ValueError(
                    f"delay_estimator.search {self.delay_estimator['search']} must lie within ±{radius:.4f} s, "
                    "the delays the simulated IMU log covers at this imu preset and error_level"
                )
        if source == "bsds500":
            self.root = bsds.resolve_root(root)
            self.ids = bsds.list_ids(self.root, split)
            self._length = len(self.ids) * PATCHES_PER_IMAGE if split == "train" else len(self.ids)
        else:
            self.root, self.ids = None, []
            check_int("image_size", self.image_size, 8)
            self._length = int(length if length is not None else DEADLEAVES_LENGTHS[split])
        if length is not None and source == "bsds500":
            raise ValueError("length applies to source='deadleaves' only; BSDS500 splits have fixed sizes")
        self.cache_dir = self._prepare_cache(cache_dir) if cache_dir is not None else None
        # Only a recovered kernel needs the search; the other sources ignore the setting.
        use_delay_cache = delay_cache_dir is not None and kernel_source == "recovered"
        self.delay_cache_dir = self._prepare_cache(delay_cache_dir, "delays") if use_delay_cache else None

    # ----------------------------------------------------------------------------- identity
    def config(self) -> dict:
        """Everything an item depends on besides its index (the cache key)."""
        return {
            "version": CACHE_VERSION,
            "source": self.source,
            "split": self.split,
            "ids": self.ids,
            "imu": self.imu.as_dict(),
            "error_level": self.error_level,
            "seed": self.seed,
            "kernel_size": self.kernel_size,
            "num_poses": self.num_poses,
            "noise_std": self.noise_std,
            "channels": self.channels,
            "edge_rule": self.edge_rule,
            "image_size": self.image_size if self.source == "deadleaves" else None,
            "length": self._length,
            "crop_size": self.crop_size,
            "recenter_kernel": self.recenter_kernel,
            "kernel_source": self.kernel_source,
            "delay_estimator": self.delay_estimator if self.kernel_source == "recovered" else None,
        }

    def config_hash(self) -> str:
        return _digest(self.config())

    def __len__(self) -> int:
        return self._length

    # ----------------------------------------------------------------------------- items
    def __getitem__(self, index: int) -> dict:
        if not 0 <= index < self._length:
            raise IndexError(f"index {index} out of range for {self._length} items")
        if self.cache_dir is not None:
            path = self.cache_dir / f"{index:06d}.pt"
            if path.is_file():
                try:
                    return torch.load(path, weights_only=True)
                except Exception:  # noqa: BLE001  (an unreadable entry is regenerated, never trusted)
                    path.unlink(missing_ok=True)
            item = self.generate(index)
            with atomic_path(path) as tmp:
                torch.save(item, tmp)
            return item
        return self.generate(index)

    def _scene(self, index: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, dict]:
        """Sharp RGB-or-grey image ``(H, W, 3)`` float32, edge target ``(H, W)`` and provenance."""
        if self.source == "deadleaves":
            grey, boundaries = dead_leaves(self.image_size, rng)
            return np.repeat(grey[..., None], 3, axis=2), boundaries.astype(np.float32), {"image_id": f"dl{index}"}
        if self.split == "train":
            image_index, row, col = patch_location(index)
        else:
            image_index, row, col = index, 0, 0
        image_id = self.ids[image_index]
        rgb = bsds.read_image(bsds.image_path(self.root, self.split, image_id))
        boundaries = bsds.read_boundaries(bsds.truth_path(self.root, self.split, image_id))
        target = bsds.edge_target(boundaries, self.edge_rule)
        if rgb.shape[:2] != target.shape:
            raise ValueError(f"image {image_id} and its ground truth differ in size: {rgb.shape[:2]} vs {target.shape}")
        transposed = False
        if self.split == "train":
            if rgb.shape[0] > rgb.shape[1]:  # portrait: turn to landscape for the patch grid
                rgb, target, transposed = rgb.transpose(1, 0, 2), target.T, True
            if rgb.shape[:2] != (SHORT_SIDE, LONG_SIDE):
                raise ValueError(f"BSDS500 image {image_id} is {rgb.shape[:2]}, expected 321 × 481 or 481 × 321")
            rgb = rgb[row : row + PATCH, col : col + PATCH]
            target = target[row : row + PATCH, col : col + PATCH]
        info = {"image_id": image_id, "crop": (row, col), "transposed": transposed}
        return rgb.astype(np.float32) / 255.0, np.ascontiguousarray(target, dtype=np.float32), info

    def _kernels(self, trace: dict, intrinsics: torch.Tensor, centre: torch.Tensor, dtype: torch.dtype = torch.float32):
        """Exact homographies and both kernels, or ``None`` if a kernel leaves the support.

        ``dtype`` of the rates (the data set's float32; ``intrinsics`` and ``centre`` must match it).
        """
        times = torch.from_numpy(trace["timestamps"])[None]
        rates = lambda name: torch.from_numpy(trace[name]).to(dtype)[None]  # noqa: E731
        common = {"intrinsics": intrinsics, "depth": self.imu.depth, "num_poses": self.num_poses}
        exact = imu_to_homographies(
            times, rates("gyro"), rates("accel"), exposure=torch.from_numpy(trace["exposure"])[None], **common
        )
        measured = imu_to_homographies(
            times,
            rates("gyro_measured"),
            rates("accel_measured"),
            exposure=torch.from_numpy(trace["exposure_measured"])[None],
            **common,
        )
        try:
            kernel_true = kernel_from_homographies(exact, centre, self.kernel_size)
            kernel = kernel_from_homographies(measured, centre, self.kernel_size)
        except ValueError:
            return None
        return exact, kernel_true[0], kernel[0]

    def generate(self, index: int) -> dict:
        """Make item ``index`` from scratch (no cache)."""
        streams = np.random.SeedSequence([self.seed, _SPLIT_CODES[self.split], index]).spawn(5)
        # Independent streams: scene, motion, image noise, crop, log (each added later than the one before
        # it; spawned children do not depend on how many are spawned, so earlier items stay as they were).
        scene_seed, motion_seed, noise_seed, crop_seed, log_seed = streams
        rgb, target, info = self._scene(index, np.random.default_rng(scene_seed))
        height, width = target.shape
        image = rgb if self.channels == 3 else cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)[..., None]
        sharp = torch.from_numpy(np.ascontiguousarray(image.transpose(2, 0, 1)))
        window = None
        if self.crop_size is not None:
            crop_rng = np.random.default_rng(crop_seed)
            top = int(crop_rng.integers(0, height - self.crop_size + 1))
            left = int(crop_rng.integers(0, width - self.crop_size + 1))
            window = (slice(top, top + self.crop_size), slice(left, left + self.crop_size))
            centre = torch.tensor([[left + (self.crop_size - 1) / 2, top + (self.crop_size - 1) / 2]])
        else:
            centre = torch.tensor([[(width - 1) / 2, (height - 1) / 2]])
        motion_rng = np.random.default_rng(motion_seed)
        for redraws in range(self.max_redraws):  # noqa: B007  (the count is reported in the item)
            trace = simulate_trace(self.imu, motion_rng, self.error_level)
            shift = torch.from_numpy(trace["principal_shift"] * np.array([width, height]))
            # Formed in float64 and then rounded, as the trace values are.
            intrinsics = pinhole_intrinsics(self.imu.focal, (height, width), dtype=torch.float64, principal_shift=shift)
            intrinsics = intrinsics.float()
            rendered = self._kernels(trace, intrinsics, centre)
            if rendered is not None:
                break
        else:
            raise RuntimeError(
                f"item {index}: no IMU draw in {self.max_redraws} fits kernel_size={self.kernel_size}; "
                "raise kernel_size or lower the motion"
            )
        homographies, kernel_true, kernel = rendered
        blurred = homography_blur(sharp[None], homographies)[0]
        noise = np.random.default_rng(noise_seed).standard_normal(blurred.shape).astype(np.float32) * self.noise_std
        blurred = (blurred + torch.from_numpy(noise)).clamp(0, 1)
        extended = extend_measured_log(trace, self.imu, np.random.default_rng(log_seed), self.error_level)
        # The log as a delay search reads it (keyword arguments of imuedge.delay), converted once.
        log = {
            "timestamps": torch.from_numpy(extended["log_timestamps"]),
            "gyro": torch.from_numpy(extended["log_gyro"]).float(),
            "accel": torch.from_numpy(extended["log_accel"]).float(),
            "exposure": torch.from_numpy(trace["exposure_measured"]),
        }
        recovered = None
        if self.kernel_source == "recovered":
            recovered = self._recover(index, blurred, log, intrinsics, centre)
            kernel = recovered.kernel[0].float()
        elif self.kernel_source in ("mean_delay", "oracle_delay"):
            known = self.error_level * self.imu.delay_mean if self.kernel_source == "mean_delay" else trace["delay"]
            kernel = self._kernel_at_delay(log, intrinsics, centre, float(known))
        if window is not None:
            sharp, blurred = sharp[:, window[0], window[1]], blurred[:, window[0], window[1]]
            target = np.ascontiguousarray(target[window])
            row, col = info.get("crop", (0, 0))
            info["crop"] = (row + window[0].start, col + window[1].start)
        if self.kernel_source == "exact":
            kernel = kernel_true.clone()
        elif self.recenter_kernel:
            kernel = recenter_kernel(kernel, kernel_true)
        item = {
            "sharp": sharp,
            "blurred": blurred,
            "kernel": kernel,
            "kernel_true": kernel_true,
            "edges": torch.from_numpy(target)[None],
            "intrinsics": intrinsics[0],
            "depth": torch.tensor(self.imu.depth),
            "noise_std": torch.tensor(self.noise_std),
            "index": index,
            "redraws": redraws,
            "crop": torch.tensor(info.get("crop", (0, 0))),
            "transposed": info.get("transposed", False),
            "image_id": info["image_id"],
        }
        for name in ("timestamps", "exposure", "exposure_measured", "delay"):
            item[name] = torch.from_numpy(np.asarray(trace[name], dtype=np.float64))
        for name in ("gyro", "accel", "gyro_measured", "accel_measured", "principal_shift"):
            item[name] = torch.from_numpy(trace[name]).float()
        for name in ("timestamps", "gyro", "accel"):
            item[f"log_{name}"] = log[name]
        if recovered is not None:
            item["delay_recovered"] = torch.tensor(recovered.delay, dtype=torch.float64)
            item["delay_interval"] = torch.tensor(recovered.interval, dtype=torch.float64)
            item["delay_observable"] = torch.tensor(recovered.observable)
        return item

    def _kernel_at_delay(self, log: dict, intrinsics: torch.Tensor, centre: torch.Tensor, delay: float):
        """The measured log's kernel of ``centre`` over ``exposure_measured - delay``, ``(1, k, k)``."""
        from imuedge.delay import delay_kernel

        kernel = delay_kernel(
            **log,
            intrinsics=intrinsics[0],
            delay=delay,
            center=centre[0],
            kernel_size=self.kernel_size,
            depth=self.imu.depth,
            num_poses=self.num_poses,
        )
        return kernel[0].float()

    def _recover(self, index: int, blurred: torch.Tensor, log: dict, intrinsics: torch.Tensor, centre: torch.Tensor):
        """:func:`imuedge.delay.estimate_delay` on the whole blurred image, its kernel at ``centre``.

        With a delay cache, a stored delay is read instead of searched, and a new one is stored.
        """
        stored = self._stored_delay(index)
        if stored is not None:
            kernel = self._kernel_at_delay(log, intrinsics, centre, stored.delay)
            return SimpleNamespace(
                kernel=kernel[None], delay=stored.delay, interval=stored.interval, observable=stored.observable
            )
        recovered = self._search_delay(blurred, log, intrinsics, centre)
        if self.delay_cache_dir is not None:
            with atomic_path(self._delay_path(index)) as tmp:
                tmp.write_text(json.dumps(_delay_record(recovered)))
        return recovered

    def _search_delay(self, blurred: torch.Tensor, log: dict, intrinsics: torch.Tensor, centre: torch.Tensor):
        from imuedge.delay import estimate_delay

        grey = blurred if blurred.shape[0] == 1 else blurred.mean(0, keepdim=True)
        try:
            return estimate_delay(
                grey[None],
                **log,
                intrinsics=intrinsics[0],
                depth=self.imu.depth,
                kernel_size=self.kernel_size,
                num_poses=self.num_poses,
                center=centre[0].double(),
                **self.delay_estimator,
            )
        except ValueError:  # no candidate's kernel fits the support: keep the measured window, unobservable
            kernel = self._kernel_at_delay(log, intrinsics, centre, 0.0)
            search = self.delay_estimator["search"]
            return SimpleNamespace(kernel=kernel[None], delay=0.0, interval=search, observable=False)

    def _delay_path(self, index: int) -> Path:
        return self.delay_cache_dir / f"{index:06d}.json"

    def _stored_delay(self, index: int) -> SimpleNamespace | None:
        """The cached recovered delay of item ``index``, or ``None`` (no cache, not stored yet, unreadable)."""
        if self.delay_cache_dir is None:
            return None
        path = self._delay_path(index)
        if not path.is_file():
            return None
        try:
            record = _delay_record(SimpleNamespace(**json.loads(path.read_text())))
            return SimpleNamespace(**{**record, "interval": tuple(record["interval"])})
        except (OSError, ValueError, AttributeError, TypeError):  # an unreadable entry is searched again, never trusted
            path.unlink(missing_ok=True)
            return None

    # ----------------------------------------------------------------------------- cache
    def delay_config(self) -> dict:
        """What a recovered delay depends on (the delay cache's key): :meth:`config` without the
        training crop and the kernel re-centring, which act after the search on the whole image."""
        config = {k: v for k, v in self.config().items() if k not in ("crop_size", "recenter_kernel")}
        return {**config, "delay_version": DELAY_CACHE_VERSION}

    def _prepare_cache(self, cache_dir: str | Path, kind: str = "items") -> Path:
        # Items and delays live apart: a delay cache holds no images, and crop settings share it.
        config = self.config() if kind == "items" else self.delay_config()
        digest = _digest(config)
        prefix = "" if kind == "items" else f"{kind}-"
        folder = Path(cache_dir) / f"{prefix}{self.source}-{self.split}-{digest}"
        manifest = folder / "manifest.json"
        if manifest.is_file():
            stored = json.loads(manifest.read_text())
            if stored.get("config") != json.loads(json.dumps(config)):
                raise ValueError(f"cache manifest {manifest} does not match this dataset's config; delete the folder")
        else:
            folder.mkdir(parents=True, exist_ok=True)
            with atomic_path(manifest) as tmp:
                tmp.write_text(json.dumps({"hash": digest, "config": config}, indent=1, sort_keys=True))
        return folder

    def fill_cache(self, progress: bool = True) -> int:
        """Generate every missing cached item (resumable: present ones are kept); returns how many were made."""
        if self.cache_dir is None:
            raise ValueError("fill_cache needs a dataset built with cache_dir")
        missing = [i for i in range(self._length) if not (self.cache_dir / f"{i:06d}.pt").is_file()]
        return _fill(missing, self.__getitem__, f"caching {self.source}/{self.split}", progress)

    def fill_delay_cache(self, indices=None, progress: bool = True) -> int:
        """Recover and store the delay of every item of ``indices`` (default: all) not stored yet.

        Resumable and safe to run in several processes on disjoint (or even overlapping) index
        sets: each delay is written atomically. Returns how many were searched.
        """
        if self.delay_cache_dir is None:
            raise ValueError("fill_delay_cache needs a dataset with kernel_source='recovered' and a delay_cache_dir")
        indices = range(self._length) if indices is None else [int(i) for i in indices]
        missing = [i for i in indices if not self._delay_path(i).is_file()]
        return _fill(missing, self.generate, f"recovering delays {self.source}/{self.split}", progress)
