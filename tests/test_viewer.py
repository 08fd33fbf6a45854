"""The pyvista viewer (issue 6): offscreen renders that show the dog."""

import numpy as np
import pytest

from warpquad import rollout
from warpquad.cli import main
from warpquad.usd import BODY_COLOUR, export
from warpquad.viewer import load_scene

pytest.importorskip("pyvista")
Image = pytest.importorskip("PIL.Image")


@pytest.fixture(scope="module")
def stage(dog, tmp_path_factory):
    traj = rollout(dog, "trot", 1.0, worlds=1, record_hz=30)
    return export(traj, dog, tmp_path_factory.mktemp("stage") / "trot.usda")


def _coat_pixels(img):
    """Mask of pixels in the dog's coat colour (tan, under any shading)."""
    rgb = img[..., :3].astype(float)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    want = np.array(BODY_COLOUR)
    ratio_rg, ratio_rb = want[1] / want[0], want[2] / want[0]
    return (
        (r > 40) & (np.abs(g / np.maximum(r, 1) - ratio_rg) < 0.12) & (np.abs(b / np.maximum(r, 1) - ratio_rb) < 0.12)
    )


def test_png_shows_the_dog_in_frame(stage, tmp_path):
    out = tmp_path / "frame.png"
    assert main(["view", str(stage), "--out", str(out), "--size", "400x300", "--quiet"]) == 0
    img = np.asarray(Image.open(out))
    assert img.shape[:2] == (300, 400)
    assert img[..., :3].std() > 10, "blank image"
    coat = _coat_pixels(img)
    h, w = coat.shape
    centre = coat[h // 4 : 3 * h // 4, w // 4 : 3 * w // 4]
    assert centre.sum() > 500, f"only {centre.sum()} dog-coloured pixels near the centre"
    assert coat.sum() - centre.sum() < centre.sum()


@pytest.mark.parametrize("camera", ["side", "top"])
def test_gif_and_compare(stage, tmp_path, camera):
    out = tmp_path / "anim.gif"
    assert (
        main(
            [
                "view",
                str(stage),
                "--out",
                str(out),
                "--fps",
                "5",
                "--camera",
                camera,
                "--compare",
                str(stage),
                "--size",
                "240x180",
                "--quiet",
            ]
        )
        == 0
    )
    gif = Image.open(out)
    assert gif.size == (480, 180) and gif.n_frames >= 4
    # a frame every 200 ms of stage time (pillow merges identical neighbours, adding up their time)
    expected = len(load_scene(stage, fps=5).times)
    assert expected == 5  # 1 s recorded every 33 ms: the last sample is 0.99 s
    frames, total = [], 0
    for k in range(gif.n_frames):
        gif.seek(k)
        total += gif.info["duration"]
        frames.append(np.asarray(gif.convert("RGB")))
    assert total == 200 * expected
    assert _coat_pixels(frames[-1]).sum() > 100
    assert np.abs(frames[0].astype(int) - frames[-1]).sum() > 0, "the animation does not move"


def test_clear_errors(stage, tmp_path, capsys, monkeypatch):
    assert main(["view", str(tmp_path / "missing.usda"), "--out", str(tmp_path / "x.png")]) == 2
    assert main(["view", str(stage), "--out", str(tmp_path / "x.bmp")]) == 2
    assert main(["view", str(stage), "--out", str(tmp_path / "x.png"), "--size", "big"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and "missing.usda" in err[0] and ".png" in err[1] and "--size" in err[2]
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["view", str(stage)]) == 2
    assert "--out" in capsys.readouterr().err
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        assert main(["view", str(stage), "--out", str(tmp_path / "x.mp4")]) == 2
        assert "imageio-ffmpeg" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_overview_frames_the_whole_path(dog, tmp_path):
    """The overview camera is fixed above the whole path: a 3-s trot (about 6 m) fits in
    the frame with margin, where a tracking camera shows only the last metre or two."""
    traj = rollout(dog, "trot", 3.0, worlds=1, record_hz=30)
    stage = export(traj, dog, tmp_path / "trot.usda")
    out = tmp_path / "overview.png"
    assert main(["view", str(stage), "--out", str(out), "--camera", "overview", "--size", "400x200", "--quiet"]) == 0
    img = np.asarray(Image.open(out))[..., :3].astype(int)
    # the path is drawn in blue (0.15, 0.35, 0.75)
    path = (img[..., 2] > 150) & (img[..., 2] - img[..., 0] > 80)
    cols = np.flatnonzero(path.any(axis=0))
    assert cols.size, "no path drawn"
    assert cols.min() > 4 and cols.max() < 396, "the path leaves the frame"
    assert cols.max() - cols.min() > 0.5 * 400, "the path does not span the frame"
    assert _coat_pixels(np.asarray(Image.open(out))).sum() > 20, "the dog is not in the frame"
