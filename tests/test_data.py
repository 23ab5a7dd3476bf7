"""Synthetic data set: patch grid, BSDS500 reading, dead-leaves scenes, item physics, determinism, cache."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_module
from hydra.utils import instantiate
from torch.utils.data import DataLoader

from imuedge import homography_blur, imu_to_homographies, kernel_from_homographies
from imuedge.data import BlurEdgeDataModule, SyntheticBlurDataset, bsds
from imuedge.data.deadleaves import dead_leaves
from imuedge.data.patches import LONG_OFFSETS, PATCHES_PER_IMAGE, SHORT_OFFSETS, patch_location
from imuedge.imu import load_preset
from imuedge.paths import bsds500_root

HAS_BSDS = (bsds500_root() / "data" / "images").is_dir()
needs_bsds = pytest.mark.skipif(not HAS_BSDS, reason=f"BSDS500 not found at {bsds500_root()} (set IMUEDGE_BSDS500)")


def _small(**kwargs) -> SyntheticBlurDataset:
    # The mild shake keeps small scenes and supports fast (the calibrated preset needs 129).
    settings = {"source": "deadleaves", "image_size": 48, "length": 12, "kernel_size": 41, "imu": "handshake_mild"}
    settings.update(kwargs)
    return SyntheticBlurDataset(**settings)


def _same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for name in a:
        if torch.is_tensor(a[name]):
            torch.testing.assert_close(a[name], b[name], rtol=0, atol=0)
        else:
            assert a[name] == b[name], name


# ----------------------------------------------------------------------------- patch grid
def test_patch_grid_follows_the_paper_strides():
    assert SHORT_OFFSETS == [0, 1, 33, 65] and SHORT_OFFSETS[-1] + 256 == 321
    assert LONG_OFFSETS[:6] == [0, 1, 2, 3, 5, 9] and len(LONG_OFFSETS) == 60
    assert np.all(np.diff(LONG_OFFSETS[4:]) == 4) and LONG_OFFSETS[-1] + 256 == 481
    assert PATCHES_PER_IMAGE * 200 == 48_000
    assert patch_location(0) == (0, 0, 0)
    assert patch_location(61) == (0, 1, 1)
    assert patch_location(240 * 7 + 60 * 3 + 59) == (7, 65, 225)


# ----------------------------------------------------------------------------- dead leaves
def test_dead_leaves_boundaries_are_exact_label_changes():
    image, boundaries = dead_leaves(64, np.random.default_rng(0))
    assert image.dtype == np.float32 and 0 <= image.min() and image.max() <= 1
    assert 0.01 < boundaries.mean() < 0.3
    # Across a boundary pixel and its neighbour the image jumps; away from boundaries it is smooth.
    jumps = np.abs(np.diff(image, axis=1))
    on = jumps[boundaries[:, :-1]].mean()
    interior = ~(boundaries[:, :-1] | boundaries[:, 1:])
    interior[:, 1:] &= ~boundaries[:, :-2]
    assert on > 5 * jumps[interior].mean()
    again, _ = dead_leaves(64, np.random.default_rng(0))
    np.testing.assert_array_equal(image, again)


# ----------------------------------------------------------------------------- item physics
def test_blurred_is_homography_blur_of_sharp_under_the_exact_trace():
    item = _small(noise_std=0.0)[3]
    h = imu_to_homographies(
        item["timestamps"][None],
        item["gyro"][None],
        item["accel"][None],
        item["intrinsics"][None],
        item["exposure"][None],
        depth=float(item["depth"]),
        num_poses=30,
    )
    torch.testing.assert_close(item["blurred"], homography_blur(item["sharp"][None], h)[0].clamp(0, 1))
    centre = torch.tensor([[23.5, 23.5]])
    torch.testing.assert_close(item["kernel_true"], kernel_from_homographies(h, centre, 41)[0])


def test_image_noise_has_the_configured_std():
    clean, noisy = _small(noise_std=0.0)[5], _small(noise_std=0.02)[5]
    residual = noisy["blurred"] - clean["blurred"]
    inside = (clean["blurred"] > 0.1) & (clean["blurred"] < 0.9)  # clipping aside
    assert residual[inside].std().item() == pytest.approx(0.02, rel=0.1)
    _same({k: clean[k] for k in ("sharp", "kernel")}, {k: noisy[k] for k in ("sharp", "kernel")})


def test_estimated_kernel_differs_by_the_error_model_only():
    item = _small()[2]
    h = imu_to_homographies(
        item["timestamps"][None],
        item["gyro_measured"][None],
        item["accel_measured"][None],
        item["intrinsics"][None],
        item["exposure_measured"][None],
        depth=float(item["depth"]),
    )
    torch.testing.assert_close(item["kernel"], kernel_from_homographies(h, torch.tensor([[23.5, 23.5]]), 41)[0])
    assert not torch.equal(item["kernel"], item["kernel_true"])
    exact = dataclasses.replace(load_preset("handshake"), delay_mean=0.0, delay_std=0.0, noise_ratio=0.0)
    perfect = _small(imu=exact)[2]
    torch.testing.assert_close(perfect["kernel"], perfect["kernel_true"], rtol=0, atol=0)


def test_items_have_the_documented_format():
    item = _small()[0]
    assert item["sharp"].shape == item["blurred"].shape == (1, 48, 48)
    assert item["kernel"].shape == item["kernel_true"].shape == (1, 41, 41)
    assert item["edges"].shape == (1, 48, 48) and set(item["edges"].unique().tolist()) <= {0.0, 1.0}
    torch.testing.assert_close(item["kernel"].sum(), torch.tensor(1.0))
    assert item["gyro"].shape == item["gyro_measured"].shape == (len(item["timestamps"]), 3)
    rgb = _small(channels=3)[0]
    assert rgb["sharp"].shape == (3, 48, 48)


# ----------------------------------------------------------------------------- determinism
def test_items_are_deterministic_in_any_order_and_any_worker():
    dataset = _small()
    forward = [dataset[i] for i in range(len(dataset))]
    fresh = _small()
    for i in reversed(range(len(dataset))):
        _same(fresh[i], forward[i])
    loader = DataLoader(_small(), batch_size=None, num_workers=2, shuffle=False)
    for i, item in enumerate(loader):
        _same(item, forward[i])
    other = _small(seed=1)[0]
    assert not torch.equal(other["blurred"], forward[0]["blurred"])
    assert not torch.equal(other["gyro"], forward[0]["gyro"])


def test_splits_differ_and_lengths_are_configurable():
    train, test = _small(split="train")[0], _small(split="test")[0]
    assert not torch.equal(train["sharp"], test["sharp"])
    assert len(SyntheticBlurDataset(source="deadleaves", split="val")) == 32
    with pytest.raises(IndexError, match="out of range"):
        _small()[12]


# ----------------------------------------------------------------------------- cache
def test_cache_reads_back_identical_items_and_never_a_stale_one(tmp_path):
    reference = _small()
    cached = _small(cache_dir=tmp_path)
    assert cached.fill_cache(progress=False) == 12
    assert _small(cache_dir=tmp_path).fill_cache(progress=False) == 0  # resumable: nothing left to do
    folder = cached.cache_dir
    assert json.loads((folder / "manifest.json").read_text())["hash"] == cached.config_hash()
    for i in (0, 7):
        _same(_small(cache_dir=tmp_path)[i], reference[i])
    assert _small(cache_dir=tmp_path, seed=3).cache_dir != folder  # another config, another folder
    (folder / "000004.pt").write_bytes(b"truncated")  # an unreadable entry is regenerated
    _same(_small(cache_dir=tmp_path)[4], reference[4])
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest["config"]["seed"] = 99
    (folder / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(ValueError, match="does not match"):
        _small(cache_dir=tmp_path)


def test_bad_arguments_name_themselves():
    with pytest.raises(ValueError, match="source must be one of"):
        SyntheticBlurDataset(source="imagenet")
    with pytest.raises(ValueError, match="split must be one of"):
        SyntheticBlurDataset(split="dev")
    with pytest.raises(ValueError, match="kernel_size must be odd"):
        SyntheticBlurDataset(kernel_size=64)
    with pytest.raises(ValueError, match="channels must be 1 or 3"):
        SyntheticBlurDataset(channels=2)
    with pytest.raises(TypeError, match="imu must be"):
        SyntheticBlurDataset(imu=3)
    with pytest.raises(RuntimeError, match="no IMU draw in 2 fits kernel_size=5"):
        _small(kernel_size=5, max_redraws=2)[0]


def test_missing_bsds_root_says_where_it_looked_and_how_to_set_it(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"BSDS500 not found at .*data\.root=.*IMUEDGE_BSDS500"):
        SyntheticBlurDataset(source="bsds500", root=tmp_path / "nowhere")


def test_corrupt_and_missing_files_are_named(tmp_path):
    (tmp_path / "bad.mat").write_bytes(b"MATLAB 5.0 MAT-file, but nothing else")
    with pytest.raises(ValueError, match="bad.mat"):
        bsds.read_boundaries(tmp_path / "bad.mat")
    with pytest.raises(FileNotFoundError, match="gone.mat"):
        bsds.read_boundaries(tmp_path / "gone.mat")
    (tmp_path / "bad.jpg").write_bytes(b"not a jpeg")
    with pytest.raises(ValueError, match="bad.jpg"):
        bsds.read_image(tmp_path / "bad.jpg")


# ----------------------------------------------------------------------------- DataModule
def test_datamodule_from_hydra_config_yields_batches():
    with initialize_config_module(config_module="imuedge.conf", version_base="1.3"):
        cfg = compose(
            "data_stats",
            overrides=[
                "+data=deadleaves",
                "imu=handshake_mild",
                "data.image_size=32",
                "data.kernel_size=33",
                "data.lengths={train: 8, val: 4, test: 4}",
            ],
        )
    module = instantiate(cfg.data, _convert_="all")
    assert isinstance(module, BlurEdgeDataModule)
    module.setup("fit")
    batch = next(iter(module.train_dataloader()))
    assert batch["blurred"].shape == (4, 1, 32, 32) and batch["kernel"].shape == (4, 1, 33, 33)
    assert len(module.val_dataloader()) == 1
    assert module.hparams.imu["process"] == "smooth"


# ----------------------------------------------------------------------------- BSDS500
@needs_bsds
def test_bsds_split_sizes():
    assert len(SyntheticBlurDataset(source="bsds500", split="train")) == 48_000
    assert len(SyntheticBlurDataset(source="bsds500", split="val")) == 100
    assert len(SyntheticBlurDataset(source="bsds500", split="test")) == 200


@needs_bsds
def test_bsds_patches_are_crops_of_the_landscape_image():
    dataset = SyntheticBlurDataset(source="bsds500", split="train", channels=3)
    for index in (0, 240 * 3 + 61, 240 * 199 + 239):
        item = dataset.generate(index)
        image_index, row, col = patch_location(index)
        image_id = dataset.ids[image_index]
        rgb = bsds.read_image(bsds.image_path(None, "train", image_id))
        target = bsds.edge_target(bsds.read_boundaries(bsds.truth_path(None, "train", image_id)))
        if rgb.shape[0] > rgb.shape[1]:
            rgb, target = rgb.transpose(1, 0, 2), target.T
            assert item["transposed"]
        expected = torch.from_numpy(rgb[row : row + 256, col : col + 256].astype(np.float32) / 255).permute(2, 0, 1)
        torch.testing.assert_close(item["sharp"], expected)
        torch.testing.assert_close(item["edges"][0], torch.from_numpy(target[row : row + 256, col : col + 256]))
        assert item["crop"].tolist() == [row, col] and item["sharp"].shape == (3, 256, 256)


@needs_bsds
def test_bsds_test_images_keep_their_orientation():
    dataset = SyntheticBlurDataset(source="bsds500", split="test")
    shapes = set()
    for index in range(0, 200, 7):
        image_id = dataset.ids[index]
        height, width = bsds.read_image(bsds.image_path(None, "test", image_id)).shape[:2]
        shapes.add((height, width))
    assert shapes == {(321, 481), (481, 321)}
    item = dataset[0]
    assert (
        item["sharp"].shape[1:]
        == item["edges"].shape[1:]
        == bsds.read_image(bsds.image_path(None, "test", dataset.ids[0])).shape[:2]
    )


@needs_bsds
@pytest.mark.parametrize("split", bsds.SPLITS)
def test_bsds_edges_load_for_every_annotator(split):
    for image_id in bsds.list_ids(None, split):
        maps = bsds.read_boundaries(bsds.truth_path(None, split, image_id))
        assert 4 <= maps.shape[0] <= 9 and maps.shape[1:] in ((321, 481), (481, 321))
        assert all(m.any() for m in maps)
        target = bsds.edge_target(maps)
        assert target.max() <= 1 and np.isin(target * maps.shape[0], np.arange(maps.shape[0] + 1)).all()


# ----------------------------------------------------------------------------- training options
def test_crop_is_a_window_of_the_whole_blurred_item_with_the_windows_kernels():
    whole, cropped = _small(split="train", noise_std=0.0), _small(split="train", noise_std=0.0, crop_size=24)
    for index in (0, 7):
        full, item = whole[index], cropped[index]
        row, col = item["crop"].tolist()
        window = (slice(row, row + 24), slice(col, col + 24))
        assert item["blurred"].shape == (1, 24, 24) and 0 <= row <= 24 and 0 <= col <= 24
        # Blurred first, cropped after: the window is exactly the whole item's (true borders).
        for name in ("sharp", "blurred", "edges"):
            torch.testing.assert_close(item[name], full[name][:, window[0], window[1]], rtol=0, atol=0)
        h = imu_to_homographies(
            item["timestamps"][None],
            item["gyro"][None],
            item["accel"][None],
            item["intrinsics"][None],
            item["exposure"][None],
            depth=float(item["depth"]),
            num_poses=30,
        )
        centre = torch.tensor([[col + 11.5, row + 11.5]])
        torch.testing.assert_close(item["kernel_true"], kernel_from_homographies(h, centre, 41)[0])
    assert _small(split="val", crop_size=24)[0]["blurred"].shape == (1, 48, 48)  # training split only
    with pytest.raises(ValueError, match="crop_size"):
        _small(split="train", crop_size=64)


def test_recentred_kernel_has_the_true_centroid_and_the_oracle_is_the_true_kernel():
    from imuedge.data.synthetic import kernel_centroid

    plain, moved = _small(split="train")[2], _small(split="train", recenter_kernel=True)[2]
    before = (kernel_centroid(plain["kernel"][0]) - kernel_centroid(plain["kernel_true"][0])).norm()
    after = (kernel_centroid(moved["kernel"][0]) - kernel_centroid(moved["kernel_true"][0])).norm()
    assert before > 0.3 and after < 0.02
    assert moved["kernel"].min() >= 0 and moved["kernel"].sum().item() == pytest.approx(1.0, abs=1e-5)
    assert torch.corrcoef(torch.stack([plain["kernel"].flatten(), moved["kernel"].flatten()]))[0, 1] < 1
    _same(
        {k: plain[k] for k in ("sharp", "blurred", "kernel_true")},
        {k: moved[k] for k in ("sharp", "blurred", "kernel_true")},
    )
    # Validation and test items keep the honest estimate.
    _same({"k": _small(split="val")[1]["kernel"]}, {"k": _small(split="val", recenter_kernel=True)[1]["kernel"]})
    oracle = _small(split="val", kernel_source="exact")[1]
    torch.testing.assert_close(oracle["kernel"], oracle["kernel_true"], rtol=0, atol=0)
    with pytest.raises(ValueError, match="kernel_source"):
        _small(kernel_source="true")
