"""Reference generators and the reference CSV reader."""

import numpy as np
import pytest

from cartpush.planning.geometry import wrap

from cartpush.planning.references import GENERATORS, ReferenceError, read_csv, write_csv


@pytest.mark.parametrize("name", list(GENERATORS))
def test_generators_are_sparse_timed_and_round_trip_through_csv(name, tmp_path):
    ref = GENERATORS[name]()
    assert np.all(np.diff(ref.t) > 0)
    assert np.all(np.abs(ref.poses[:, 2]) <= np.pi)
    if name != "u_turn_pose":
        step = np.hypot(*np.diff(ref.poses[:, :2], axis=0).T)
        assert step.max() < 0.25 + 4 * 0.04  # sparse waypoints 0.25 m apart, plus the noise
        assert ref.duration > 20.0
    path = tmp_path / "ref.csv"
    write_csv(ref, path)
    back = read_csv(path)
    np.testing.assert_allclose(back.poses[:, :2], ref.poses[:, :2], atol=1e-6)
    np.testing.assert_allclose(wrap(back.poses[:, 2] - ref.poses[:, 2]), 0.0, atol=1e-6)
    np.testing.assert_allclose(back.t, ref.t, atol=1e-6)


def test_steep_references_turn_sharply():
    for name in ("trapezoidal_wave", "sharp_sine", "square_wave"):
        th = np.unwrap(GENERATORS[name]().poses[:, 2])
        assert np.ptp(th) > 1.5  # headings swing by more than 85 degrees


def test_noise_is_seeded():
    a, b = GENERATORS["noisy_zigzag"](seed=1), GENERATORS["noisy_zigzag"](seed=1)
    np.testing.assert_array_equal(a.poses, b.poses)
    assert not np.array_equal(a.poses, GENERATORS["noisy_zigzag"](seed=2).poses)


def test_interpolation_holds_the_ends():
    ref = GENERATORS["sharp_sine"]()
    np.testing.assert_allclose(ref.at(-5.0), ref.poses[0])
    np.testing.assert_allclose(ref.at(ref.t[-1] + 10), ref.poses[-1])
    assert ref.window(0.0, 50, 0.1).shape == (51, 3)


def test_csv_without_t_is_timed_by_arc_length(tmp_path):
    p = tmp_path / "r.csv"
    p.write_text("x,y,theta\n0,0,0\n0.3,0,0\n0.6,0,0\n")
    np.testing.assert_allclose(read_csv(p).t, [0.0, 1.0, 2.0])


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "{p}: empty file, expected a header x,y,theta[,t]"),
        ("a,b,c\n1,2,3\n", "{p}: header must be x,y,theta or x,y,theta,t, got a,b,c"),
        ("x,y,theta\n0,0,0\n1,zz,0\n", "{p}:3: not a number: 1,zz,0"),
        ("x,y,theta\n0,0,0\n1,0\n", "{p}:3: expected 3 values, got 2"),
        ("x,y,theta\n0,0,0\n1,nan,0\n", "{p}:3: values must be finite"),
        ("x,y,theta\n0,0,0\n", "{p}: needs at least 2 poses, got 1"),
        ("x,y,theta,t\n0,0,0,0\n1,0,0,1\n2,0,0,1\n", "{p}:4: t must increase strictly"),
        ("x,y,theta\n0,0,0\n0,0,1\n", "{p}: consecutive poses must differ in position when t is not given"),
    ],
)
def test_malformed_csv_is_refused_with_one_line(tmp_path, text, message):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(ReferenceError) as err:
        read_csv(p)
    assert str(err.value) == message.format(p=p)
    assert "\n" not in str(err.value)


def test_missing_file(tmp_path):
    with pytest.raises(ReferenceError) as err:
        read_csv(tmp_path / "nope.csv")
    assert str(err.value) == f"reference file not found: {tmp_path / 'nope.csv'}"


@pytest.mark.parametrize("kind", ["corner", "u_turn", "s_bend"])
def test_noisy_references_are_their_path_moved_sideways_and_turned_by_the_noise(kind):
    from cartpush.planning.references import noisy

    clean, ref = noisy(kind, 0.0, 0, 0.0), noisy(kind, 0.05, 7, 0.2)
    assert ref.name == f"noisy_{kind}" and np.array_equal(ref.t, clean.t)
    d = ref.poses[:, :2] - clean.poses[:, :2]
    along = d[:, 0] * np.cos(clean.poses[:, 2]) + d[:, 1] * np.sin(clean.poses[:, 2])
    lateral = -d[:, 0] * np.sin(clean.poses[:, 2]) + d[:, 1] * np.cos(clean.poses[:, 2])
    np.testing.assert_allclose(along, 0.0, atol=1e-12)  # sideways only
    assert lateral[0] == 0.0 and np.std(lateral[1:]) == pytest.approx(0.05, rel=0.3)
    dth = wrap(ref.poses[1:, 2] - clean.poses[1:, 2])
    assert np.std(dth) == pytest.approx(0.2, rel=0.3)
    again = noisy(kind, 0.05, 7, 0.2)
    assert np.array_equal(again.poses, ref.poses) and not np.array_equal(noisy(kind, 0.05, 8, 0.2).poses, ref.poses)


@pytest.mark.parametrize(("args", "message"), [
    (("spiral",), "unknown noisy reference 'spiral' (choose from corner, u_turn, s_bend)"),
    (("corner", 0.06), "noise must be within 0.05 m and 0.2 rad, got 0.06 m and 0.2 rad"),
    (("corner", 0.04, 0, 0.3), "noise must be within 0.05 m and 0.2 rad, got 0.04 m and 0.3 rad"),
])
def test_noisy_references_refuse_what_they_do_not_model(args, message):
    from cartpush.planning.references import noisy

    with pytest.raises(ValueError) as err:
        noisy(*args)
    assert str(err.value) == message
