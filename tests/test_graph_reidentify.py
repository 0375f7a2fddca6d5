"""Misread landmark ids (fgloc.graph.initialise.reidentify) on a hand-built frame: the
detection's geometry puts its landmark at the position of another landmark of the map."""
from __future__ import annotations

import numpy as np

from fgloc.graph.initialise import InitialEstimate, reidentify

LANDMARKS = {1: np.array([0.0, 0.0, 0.0]), 2: np.array([1.0, 0.0, 0.0]), 3: np.array([1.0, 0.3, 0.0]),
             4: np.array([-1.0, 0.0, 0.0])}


def _init(agreeing):
    """One frame, the body 2 m above the origin, level (R_L_B = I)."""
    return InitialEstimate(o_la=0.0, R_L_B=np.eye(3)[None], p_L=np.array([[0.0, 0.0, 2.0]]),
                           from_vision=np.array([True]), agreeing=np.asarray(agreeing, bool), ola_observable=True)


def test_a_misread_id_takes_the_id_of_the_landmark_at_its_position():
    # seen: landmark 1 (straight below, labelled 1), landmark 4 labelled 2
    v_B = np.array([LANDMARKS[1] - [0, 0, 2.0], LANDMARKS[4] + [0.02, -0.01, 0] - [0, 0, 2.0]])
    ids = reidentify(_init([True, False]), np.array([0, 0]), np.array([1, 2]), v_B, LANDMARKS, radius=0.25)
    np.testing.assert_array_equal(ids, [1, 4])


def test_an_agreeing_detection_and_an_ambiguous_one_keep_their_ids():
    # labelled 4 but near both 2 and 3 (0.3 m apart, radius 0.25 around (1, 0.15)): ambiguous
    v_B = np.array([LANDMARKS[4] - [0, 0, 2.0], [1.0, 0.15, -2.0], [5.0, 5.0, -2.0]])
    ids = reidentify(_init([True, False, False]), np.array([0, 0, 0]), np.array([1, 4, 4]), v_B, LANDMARKS,
                     radius=0.25)
    np.testing.assert_array_equal(ids, [1, 4, 4])        # agreeing kept; ambiguous kept; near nothing kept


def test_a_detection_near_its_own_landmark_is_not_changed():
    v_B = np.array([LANDMARKS[2] + [0.1, 0, 0] - [0, 0, 2.0]])
    ids = reidentify(_init([False]), np.array([0]), np.array([2]), v_B, LANDMARKS, radius=0.25)
    np.testing.assert_array_equal(ids, [2])
