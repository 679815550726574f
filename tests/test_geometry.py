"""Route geometry (linefollow_env/geometry.py) against distances and poses worked out by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from linefollow_env.geometry import (
    close_pair_chunks,
    close_pairs,
    end_pose,
    find_rejoins,
    neighbour_length,
    piece_bounds,
    route_self_contacts,
    sample_route,
    segment_distance,
)
from linefollow_env.route import Arc, Route, Straight


def test_segment_distance_hand_cases():
    p0 = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [1.0, 1.0]])
    p1 = np.array([[4.0, 0.0], [4.0, 0.0], [4.0, 4.0], [1.0, 0.0], [1.0, 1.0]])
    q0 = np.array([[0.0, 2.0], [7.0, 4.0], [0.0, 4.0], [2.0, -1.0], [4.0, 5.0]])
    q1 = np.array([[4.0, 2.0], [9.0, 4.0], [4.0, 0.0], [2.0, 1.0], [4.0, 5.0]])
    # parallel 2 apart; end-to-end 3-4-5; crossing diagonals; a point 1 beyond a segment's end;
    # two points (degenerate segments) 3-4-5 apart.
    expected = [2.0, 5.0, 0.0, 1.0, 5.0]
    assert segment_distance(p0, p1, q0, q1) == pytest.approx(expected, abs=1e-12)


def test_close_pairs_equals_brute_force():
    rng = np.random.default_rng(3)
    points = rng.uniform(-5, 5, size=(400, 2))
    radius = 0.7
    i, j = close_pairs(points, radius)
    found = set(zip(i.tolist(), j.tolist(), strict=True))
    d = np.hypot(*(points[:, None, :] - points[None, :, :]).transpose(2, 0, 1))
    brute = {(a, b) for a in range(len(points)) for b in range(a + 1, len(points)) if d[a, b] < radius}
    assert found == brute
    assert len(found) == len(i)  # each pair once


def test_piece_bounds_and_end_pose_of_an_l_route():
    """Straight 2 m east, a left arc of radius 1 through 90 deg (centre (2, 1)), a corner of -90 deg,
    then 3 m east: the arc ends at (3, 1) heading north; after the corner the last leg runs east."""
    route = Route([Straight(2.0), Arc(1.0, math.pi / 2), Arc(0.0, -math.pi / 2), Straight(3.0)])
    bounds = piece_bounds(route)
    quarter = math.pi / 2
    spans = [s for b in bounds for s in b[:2]]
    assert spans == pytest.approx([0, 2, 2, 2 + quarter, 2 + quarter, 2 + quarter, 2 + quarter, 5 + quarter])
    assert bounds[2][2:] == pytest.approx((3.0, 1.0, math.pi / 2))
    assert end_pose(route) == pytest.approx((6.0, 1.0, 0.0), abs=1e-12)


def test_sample_route_spacing_and_joints():
    route = Route([Straight(1.0), Arc(0.5, math.pi), Straight(1.0)])
    points, s = sample_route(route, 0.1)
    steps = np.hypot(*np.diff(points, axis=0).T)
    assert steps.max() <= 0.1 + 1e-12  # a chord is never longer than its arc
    assert np.all(np.diff(s) > 0) and s[0] == 0 and s[-1] == pytest.approx(2 + 0.5 * math.pi)
    assert 1.0 in s.tolist() and pytest.approx(1 + 0.5 * math.pi) in s.tolist()  # joints are samples


@pytest.mark.parametrize(("clearance_m", "contacts"), [(0.5, True), (0.3, False)])
def test_a_hairpin_is_a_self_contact_only_when_its_legs_are_closer_than_the_clearance(clearance_m, contacts):
    """A 180 deg arc of radius 0.2 m between two 5 m straights: the legs run 0.4 m apart."""
    route = Route([Straight(5.0), Arc(0.2, math.pi), Straight(5.0)])
    found = route_self_contacts(route, clearance_m)
    assert bool(found) is contacts
    if contacts:
        assert found[0].distance_m == pytest.approx(0.4, abs=1e-9)
        assert found[0].s2 - found[0].s1 >= neighbour_length(clearance_m)


def test_neighbour_length_is_four_clearances():
    assert neighbour_length(0.25) == 1.0


@pytest.mark.parametrize("chunk", [1, 37, 10_000])
def test_chunked_close_pairs_are_the_same_pairs(chunk):
    """Chunks of any size (down to one candidate pair) give the same pairs, each once, and points
    piled into one cell (a route passing one place many times) come out in bounded chunks."""
    rng = np.random.default_rng(5)
    points = np.concatenate([rng.uniform(-5, 5, size=(300, 2)), rng.uniform(0, 0.01, size=(60, 2))])
    radius = 0.7
    whole = set(zip(*(a.tolist() for a in close_pairs(points, radius)), strict=True))
    chunks = list(close_pair_chunks(points, radius, chunk))
    pieces = [pair for i, j in chunks for pair in zip(i.tolist(), j.tolist(), strict=True)]
    assert set(pieces) == whole and len(pieces) == len(whole)
    assert len(whole) >= 60 * 59 // 2  # the pile's pairs are all there
    if chunk == 37:
        # Small chunks really split the search: the 60-point pile alone has 1 770 pairs.
        assert len(chunks) > 1770 // (37 + 5 * 60)


def _joints(route):
    """(s, x, y, heading) of every piece's start and of the route's end, by hand."""
    out = [(b[0], b[2], b[3], b[4]) for b in piece_bounds(route)]
    return [*out, (route.total_length_m, *end_pose(route))]


def test_rejoins_found_by_hashing_equal_the_pairwise_search():
    """Route-4's shape (a straight, a full circle back onto it, a straight) has one rejoin, with
    the zone of the circle's radius; a square of four corners ends on its start with the same
    heading (the corner before the end points elsewhere); three laps of a square rejoin at every
    lap. Every pair of joints is compared by hand for the expected set."""
    circle = Route([Straight(20.0), Arc(10.0, -2 * math.pi), Straight(30.0)])
    (rejoin,) = find_rejoins(circle, 0.25, 1.0)
    assert (rejoin.s1, rejoin.s2) == pytest.approx((20.0, 20.0 + 20 * math.pi))
    assert rejoin.zone_m == pytest.approx(2 * math.sqrt(2 * 10.0 * 0.25))
    square = Route([Straight(5.0), Arc(0.0, math.pi / 2)] * 4)
    assert [(r.s1, r.s2) for r in find_rejoins(square, 0.25, 1.0)] == [(0.0, 20.0)]
    laps = Route([Straight(5.0), Arc(0.0, math.pi / 2)] * 12)
    for route in (circle, square, laps):
        joints = _joints(route)
        expected = {
            (a[0], b[0])
            for k, a in enumerate(joints)
            for b in joints[k + 1 :]
            if b[0] - a[0] >= 1.0
            and math.hypot(b[1] - a[1], b[2] - a[2]) <= 1e-6
            and abs((b[3] - a[3] + math.pi) % (2 * math.pi) - math.pi) <= 1e-6
        }
        assert {(r.s1, r.s2) for r in find_rejoins(route, 0.25, 1.0)} == expected
    assert len(find_rejoins(laps, 0.25, 1.0)) >= 3 * 4


def test_enough_stops_at_the_first_contacts():
    """Many passes over the same 5 m: ``enough=1`` returns one contact, which is also a contact of
    the full search."""
    pieces = []
    for _ in range(20):
        pieces += [Straight(5.0), Arc(0.0, math.radians(179.0))]
    route = Route(pieces[:-1])
    every = route_self_contacts(route, 0.25)
    (first,) = route_self_contacts(route, 0.25, enough=1)
    assert len(every) > 100
    assert first.distance_m < 0.25 and first.s2 - first.s1 >= neighbour_length(0.25)
