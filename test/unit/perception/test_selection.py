"""Unit tests of dualgrasp.perception.selection's typed verdicts, its settings (perception.yaml's
``selection``) and the JSON state the localizer publishes. Eq. 11's rule itself: test_pairing.py."""
import json

import numpy as np
import pytest

from dualgrasp.config import shipped_config
from dualgrasp.errors import ConfigError
from dualgrasp.perception.selection import HandSelector, HandVerdict, SelectionSettings, SelectionTracker

BOXES = np.array([[100, 100, 400, 300], [600, 100, 900, 300]], float)
IN0, IN1, NOWHERE = [[250, 200]], [[750, 200]], [[500, 600]]


def test_every_frame_has_a_typed_verdict():
    sel = HandSelector(k=2, max_age_s=0.5, latch=True)
    assert sel.verdict is HandVerdict.NO_FRAME
    steps = [((0.0, IN0, BOXES), HandVerdict.COUNTING), ((0.1, NOWHERE, BOXES), HandVerdict.NO_BOX),
             ((0.2, np.zeros((0, 2)), BOXES), HandVerdict.NO_HAND),
             ((0.3, [[250, 200], [750, 200]], BOXES), HandVerdict.AMBIGUOUS),
             ((0.3, IN0, BOXES), HandVerdict.NOT_NEWER), ((0.4, IN0, BOXES, 2.0), HandVerdict.STALE),
             ((0.5, IN1, BOXES), HandVerdict.COUNTING), ((0.6, IN1, BOXES), HandVerdict.SELECTED),
             ((0.7, IN0, BOXES), HandVerdict.LATCHED), ((0.8, IN0, BOXES[:0]), HandVerdict.LATCHED)]
    for args, verdict in steps:
        sel.update(*args)
        assert sel.verdict is verdict, (args, sel.reason)
    assert [v for v in HandVerdict if v.ignored] == [HandVerdict.STALE, HandVerdict.NOT_NEWER]
    one = HandSelector(k=3, max_age_s=0.5, latch=False)
    one.update(0.0, [], BOXES[:1])
    assert one.verdict is HandVerdict.SINGLE_OBJECT and one.reason == "single object (T_1)"
    one.update(0.1, [], BOXES[:0])
    assert one.verdict is HandVerdict.NO_OBJECTS and one.reason == "no objects"


def test_reasons_name_objects_by_index_or_by_a_given_name():
    sel = HandSelector(k=3, max_age_s=0.5, latch=True)
    sel.update(0.0, IN1, BOXES)
    assert sel.reason == "hand on object 1: 1/3 frames"
    assert sel.describe(lambda i: f"<{i}>") == "hand on object <1>: 1/3 frames"
    sel.update(0.1, [[250, 200], [750, 200]], BOXES)
    assert sel.reason == "ambiguous: hand inside boxes [0, 1]" and sel.hits == (0, 1)
    assert sel.describe(lambda i: f"<{i}>") == "ambiguous: hand inside boxes of <0>, <1>"
    sel.update(0.2, IN0, BOXES, now=1.0)
    assert sel.reason == "hand frame is stale (0.800 s > 0.500 s): ignored"


def test_unlatched_tracker_keeps_its_selection_through_ignored_frames_only():
    tr = SelectionTracker.from_config({"k": 1, "latch": False, "max_age_s": 1.0})
    tr.update_targets(0.0, [(0, 1), (2, 3)], BOXES)
    assert tr.update_hands(0.1, IN1) == (2, 3)
    assert tr.update_hands(0.05, IN0) == (2, 3)                  # not newer: ignored, selection kept
    assert tr.update_hands(0.2, IN0, now=5.0) == (2, 3)          # stale: ignored, selection kept
    assert tr.update_hands(0.3, NOWHERE) is None                 # a real miss drops it


def test_state_is_the_published_json():
    tr = SelectionTracker.from_config({"k": 2})
    tr.update_targets(0.0, [(0, 1), (2, 3)], BOXES)
    tr.update_hands(0.1, IN1)
    state = tr.state(0.1, -1)
    assert json.loads(json.dumps(state)) == {"stamp": 0.1, "selected_index": -1, "selected_ids": None,
                                             "candidate_ids": [2, 3], "count": 1, "k": 2,
                                             "reason": "hand on object [2, 3]: 1/2 frames"}
    tr.update_hands(0.2, IN1)
    assert tr.state(0.2, 1)["selected_ids"] == [2, 3] and tr.state(0.2, 1)["selected_index"] == 1


def test_settings_are_laid_over_the_shipped_section():
    shipped = shipped_config("perception.yaml")["selection"]
    assert vars(SelectionSettings.from_mapping()) == shipped
    assert SelectionSettings.from_mapping({"k": 5}).k == 5
    with pytest.raises(ConfigError) as err:
        SelectionSettings.from_mapping({"kk": 5}, "p.yaml")
    assert err.value.key == "selection.kk" and err.value.source == "p.yaml"
    with pytest.raises(ConfigError, match="forget_after_s"):
        SelectionSettings.from_mapping({"forget_after_s": 0.0})


def test_the_hand_timeout_setting_comes_from_perception_yaml_and_is_checked():
    from dualgrasp.config import shipped_config
    from dualgrasp.errors import ConfigError
    from dualgrasp.perception.selection import SelectionSettings

    assert SelectionSettings.from_mapping({}).hand_timeout_s == shipped_config("perception.yaml")["selection"][
        "hand_timeout_s"]
    assert SelectionSettings.from_mapping({"hand_timeout_s": 0}).hand_timeout_s == 0.0
    with pytest.raises(ConfigError, match="hand_timeout_s"):
        SelectionSettings.from_mapping({"hand_timeout_s": -1.0}, "my.yaml")
