"""ROS map_server maps and the inflated costmap."""

import math

import numpy as np
import pytest

from cartpush.navigation.costmap import Costmap
from cartpush.navigation.maps import FREE, OCCUPIED, UNKNOWN, MapError, load_map


def write_map(tmp_path, pixels, yaml_extra="", origin="[-1.0, -2.0, 0.0]", resolution=0.1, binary=True):
    h, w = pixels.shape
    img = tmp_path / "m.pgm"
    if binary:
        img.write_bytes(b"P5\n# made by a test\n%d %d\n255\n" % (w, h) + pixels.astype(np.uint8).tobytes())
    else:
        img.write_text(f"P2\n{w} {h}\n255\n" + "\n".join(" ".join(map(str, row)) for row in pixels) + "\n")
    y = tmp_path / "m.yaml"
    y.write_text(f"image: m.pgm\nresolution: {resolution}\norigin: {origin}\noccupied_thresh: 0.65\nfree_thresh: 0.196\n{yaml_extra}")
    return y


def sample_pixels():
    # 4 rows x 5 cols; the top row of the image is the map's top
    p = np.full((4, 5), 254)
    p[0, 0] = 0  # black: occupied, top-left
    p[3, 4] = 0  # occupied, bottom-right
    p[1, 2] = 205  # the map_server grey: unknown
    return p


@pytest.mark.parametrize("binary", [True, False])
def test_map_semantics_and_origin(tmp_path, binary):
    m = load_map(write_map(tmp_path, sample_pixels(), binary=binary))
    assert m.shape == (4, 5) and m.resolution == 0.1 and m.origin == (-1.0, -2.0, 0.0)
    # row 0 is the bottom of the map: the image's last row
    assert m.cells[0, 4] == OCCUPIED and m.cells[3, 0] == OCCUPIED and m.cells[2, 2] == UNKNOWN
    assert (m.cells == FREE).sum() == 17
    # the bottom-right occupied cell's centre in the world
    np.testing.assert_allclose(m.occupied_points()[0], [-1.0 + 0.45, -2.0 + 0.05])
    r, c = m.world_to_cell(-1.0 + 0.45, -2.0 + 0.05)
    assert (int(r), int(c)) == (0, 4)


def test_negate_and_rotated_origin(tmp_path):
    m = load_map(write_map(tmp_path, 255 - sample_pixels(), "negate: 1\n", origin=f"[0.0, 0.0, {math.pi / 2}]"))
    assert m.cells[0, 4] == OCCUPIED
    # with yaw = 90 deg the map's x axis points along world y
    np.testing.assert_allclose(m.cell_centres([0], [4])[0], [-0.05, 0.45], atol=1e-12)


def test_costmap_inflation(tmp_path):
    p = np.full((21, 21), 254)
    p[10, 10] = 0
    m = load_map(write_map(tmp_path, p, origin="[0.0, 0.0, 0.0]"))
    cost = Costmap.inflate(m, radius=0.35)
    centre = m.cell_centres([10], [10])[0]
    assert cost.clearance(*centre) == 0.0
    assert cost.clearance(centre[0] + 0.3, centre[1]) == pytest.approx(0.3)
    assert not cost.is_free(centre[0] + 0.3, centre[1])
    assert cost.is_free(centre[0] + 0.5, centre[1])
    assert cost.lethal.sum() == np.sum(np.hypot(*np.mgrid[-10:11, -10:11]) * 0.1 <= 0.35)
    assert not cost.is_free(-5.0, -5.0)  # outside the map is not free


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        ("resolution", "{y}: resolution must be a positive number of m per cell, got -0.1"),
        ("origin", "{y}: origin must be [x, y, yaw], got [0.0, 0.0]"),
        ("thresh", "{y}: thresholds need 0 <= free_thresh < occupied_thresh <= 1, got 0.7 and 0.65"),
        ("image", "{y}: map image not found: {d}/missing.pgm"),
        ("pgm", "{d}/m.pgm: not an image map_server can read (PGM, PNG, ...): cannot identify image file '{d}/m.pgm'"),
        ("truncated", "{d}/m.pgm: PGM data truncated: 10 of 20 bytes"),
        ("yaml", "{y}: missing key 'image'"),
    ],
)
def test_bad_maps_are_refused_with_one_line(tmp_path, edit, message):
    y = write_map(tmp_path, sample_pixels())
    text = y.read_text()
    if edit == "resolution":
        y.write_text(text.replace("resolution: 0.1", "resolution: -0.1"))
    elif edit == "origin":
        y.write_text(text.replace("origin: [-1.0, -2.0, 0.0]", "origin: [0.0, 0.0]"))
    elif edit == "thresh":
        y.write_text(text.replace("free_thresh: 0.196", "free_thresh: 0.7"))
    elif edit == "image":
        y.write_text(text.replace("image: m.pgm", "image: missing.pgm"))
    elif edit == "pgm":
        (tmp_path / "m.pgm").write_bytes(b"not an image at all")
    elif edit == "truncated":
        (tmp_path / "m.pgm").write_bytes(b"P5\n5 4\n255\n" + bytes(10))
    elif edit == "yaml":
        y.write_text(text.replace("image: m.pgm\n", ""))
    with pytest.raises(MapError) as err:
        load_map(y)
    assert str(err.value) == message.format(y=y, d=tmp_path)


def test_missing_map(tmp_path):
    with pytest.raises(MapError) as err:
        load_map(tmp_path / "none.yaml")
    assert str(err.value) == f"map file not found: {tmp_path / 'none.yaml'}"
