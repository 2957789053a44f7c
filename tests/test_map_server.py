"""Map images loaded as Nav2's map_server loads them: every mode, negate, PGM and PNG (grey,
RGB, with alpha), compared cell for cell with a reference implementation of its rules written
here, pixel by pixel, from Pillow's reading of the same file; and the maps Nav2 ships."""

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from cartpush.navigation.maps import FREE, OCCUPIED, UNKNOWN, MapError, load_map


def reference_values(image_path, mode, negate, occupied_thresh, free_thresh):
    """OccupancyGrid values per Nav2's map_server rules (map_io.cpp: grey image, single
    precision, inclusive thresholds, transparent pixels unknown), pixel by pixel; row 0 =
    the image's top."""
    img = Image.open(image_path)
    alpha = img.convert("RGBA").getchannel("A") if "A" in img.getbands() else None
    grey = img.convert("L")
    f = np.float32
    out = np.zeros((img.size[1], img.size[0]), dtype=int)
    for r in range(img.size[1]):
        for c in range(img.size[0]):
            g = grey.getpixel((c, r))
            if mode == "raw":
                out[r, c] = g if g <= 100 else -1
                continue
            occ = f(g) / f(255) if negate else f(1) - f(g) / f(255)
            if occ <= f(free_thresh):
                v = 0
            elif occ >= f(occupied_thresh):
                v = 100
            elif mode == "scale":
                v = int(np.floor((occ - f(free_thresh)) / (f(occupied_thresh) - f(free_thresh)) * f(100) + f(0.5)))
            else:
                v = -1
            if alpha is not None and alpha.getpixel((c, r)) < 255:
                v = -1
            out[r, c] = v
    return out


def write(tmp_path, pixels, pil_mode, suffix, mode, negate=0, occ=0.65, free=0.196):
    image = tmp_path / f"m{suffix}"
    Image.fromarray(pixels, pil_mode).save(image)
    yaml_path = tmp_path / "m.yaml"
    yaml_path.write_text(f"image: {image.name}\nresolution: 0.05\norigin: [-1.0, 2.0, 0.0]\nnegate: {negate}\n"
                         f"occupied_thresh: {occ}\nfree_thresh: {free}\nmode: {mode}\n")
    return yaml_path, image


RNG = np.random.default_rng(7)
IMAGES = {
    "grey.png": (RNG.integers(0, 256, (9, 13), dtype=np.uint8), "L"),
    "grey.pgm": (RNG.integers(0, 256, (9, 13), dtype=np.uint8), "L"),
    "rgb.png": (RNG.integers(0, 256, (9, 13, 3), dtype=np.uint8), "RGB"),
    "rgba.png": (np.dstack([RNG.integers(0, 256, (9, 13, 3)), RNG.choice([0, 128, 255], (9, 13))]).astype(np.uint8),
                 "RGBA"),
    "la.png": (np.dstack([RNG.integers(0, 256, (9, 13)), RNG.choice([0, 255], (9, 13))]).astype(np.uint8), "LA"),
    # raw mode stores values 0..100 directly (and >100 for unknown)
    "raw.png": (RNG.choice([0, 7, 50, 99, 100, 101, 200, 255], (9, 13)).astype(np.uint8), "L"),
}


@pytest.mark.parametrize("name", list(IMAGES))
@pytest.mark.parametrize("mode", ["trinary", "scale", "raw"])
@pytest.mark.parametrize("negate", [0, 1])
def test_values_equal_the_reference_implementation(tmp_path, name, mode, negate):
    pixels, pil_mode = IMAGES[name]
    yaml_path, image = write(tmp_path, pixels, pil_mode, "." + name.split(".")[1], mode, negate, 0.6, 0.25)
    m = load_map(yaml_path)
    ref = reference_values(image, mode, negate, 0.6, 0.25)
    np.testing.assert_array_equal(m.values, ref[::-1])  # map row 0 is the image's bottom
    expected = np.where(ref[::-1] < 0, UNKNOWN, np.where(ref[::-1] >= 100, OCCUPIED, FREE))
    np.testing.assert_array_equal(m.cells, expected)
    assert m.origin == (-1.0, 2.0, 0.0) and m.shape == (9, 13)


def test_scale_mode_keeps_intermediate_values_and_the_planners_see_them_free(tmp_path):
    pixels = np.array([[255, 0, 128, 200]], dtype=np.uint8)
    yaml_path, _ = write(tmp_path, pixels, "L", ".png", "scale")
    m = load_map(yaml_path)
    scaled = [round((1 - v / 255 - 0.196) / (0.65 - 0.196) * 100) for v in (128, 200)]
    assert scaled == [67, 4]
    assert m.values.tolist() == [[0, 100, 67, 4]]
    assert m.cells.tolist() == [[FREE, OCCUPIED, FREE, FREE]]


def test_an_unknown_mode_is_refused(tmp_path):
    yaml_path, _ = write(tmp_path, np.zeros((2, 2), np.uint8), "L", ".png", "bogus")
    with pytest.raises(MapError) as err:
        load_map(yaml_path)
    assert str(err.value) == f"{yaml_path}: mode must be one of trinary, scale, raw, got 'bogus'"


NAV2_MAPS = Path(__file__).parent / "data" / "nav2_maps"


@pytest.mark.parametrize(("name", "mode", "values"), [("depot", "trinary", {0, 100}),
                                                     ("depot_speed", "scale", {0, 20, 25, 50, 100})])
def test_the_maps_nav2_ships_load(name, mode, values):
    m = load_map(NAV2_MAPS / f"{name}.yaml")
    img = Image.open(NAV2_MAPS / f"{name}.pgm")
    assert m.shape == (img.size[1], img.size[0]) and m.resolution == 0.05
    ref = reference_values(NAV2_MAPS / f"{name}.pgm", mode, 0, *THRESHOLDS[name])
    np.testing.assert_array_equal(m.values, ref[::-1])
    assert set(np.unique(m.values).tolist()) == values  # the speed mask's limits: 20, 25, 50 %
    assert (m.cells == OCCUPIED).any() and (m.cells == FREE).any()


THRESHOLDS = {"depot": (0.65, 0.25), "depot_speed": (1.0, 0.0)}


def test_the_figure_view_follows_the_origin_yaw_and_zooms_to_the_route():
    from cartpush.navigation.figures import map_corners, route_view
    from cartpush.navigation.maps import OccupancyMap

    yawed = OccupancyMap(np.zeros((100, 200), np.int8), 0.05, (1.0, -2.0, np.pi / 2))  # 10 m x 5 m, turned 90 deg
    np.testing.assert_allclose(map_corners(yawed), [[1, -2], [1, 8], [-4, 8], [-4, -2]], atol=1e-12)
    goal = (-3.0, 7.0)  # inside the turned map, outside the unturned one's box
    (x0, x1), (y0, y1) = route_view(yawed, [(0.0, 0.0), goal])
    assert (x0, x1, y0, y1) == pytest.approx((-4.0, 1.0, -2.0, 8.0))  # the whole turned map
    assert x0 <= goal[0] <= x1 and y0 <= goal[1] <= y1
    large = OccupancyMap(np.zeros((2000, 2000), np.int8), 0.05, (-50.0, -50.0, 0.0))  # 100 m x 100 m
    (x0, x1), (y0, y1) = route_view(large, [(0.0, 0.0), (3.0, 1.0)])
    assert (x0, x1, y0, y1) == (-2.5, 5.5, -2.5, 3.5)  # the route and 2.5 m of map around it


def test_the_local_planner_sees_the_border_of_occupied_and_unknown_space():
    from cartpush.navigation.maps import OccupancyMap

    cells = np.full((10, 10), FREE, np.int8)
    cells[:, :3] = OCCUPIED  # a 3-cell-thick wall
    cells[:, 7:] = UNKNOWN  # unexplored space
    m = OccupancyMap(cells, 0.1, (0.0, 0.0, 0.0))
    pts = m.obstacle_points()
    xs = np.unique(np.round(pts[:, 0], 6))
    np.testing.assert_allclose(xs, [0.25, 0.75])  # the wall's face and the unknown's edge only
    assert len(pts) == 20
    np.testing.assert_allclose(np.unique(np.round(m.obstacle_points(unknown=False)[:, 0], 6)), [0.25])
    # a nearest point is on the border: the same as from every blocked cell
    from scipy.spatial import cKDTree

    blocked = m.cell_centres(*np.nonzero(cells != FREE))
    probe = m.cell_centres(*np.nonzero(cells == FREE))
    np.testing.assert_allclose(cKDTree(pts).query(probe)[0], cKDTree(blocked).query(probe)[0])
