"""Teaching: the shipped demos yield the shipped domain, and their skills reproduce their effects in
fresh scenes (judged from simulator truth)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from py_trees.common import Status

from app.cell import Cell
from app.executor import CellExecutor
from app.judge import truth_state
from app.scene import random_scene
from app.teach import DemoError, learn, load_demo, parse_demo, perform, recording_dict, recording_from_dict
from domains import library
from domains.learn import merge
from perception.oracle import OraclePerception
from perception.scene import SceneManager
from skills.trees import action_subtree, setup_tree, tick_to_end

ROOT = Path(__file__).resolve().parents[1]
DEMOS = sorted((ROOT / "demos").glob("*.yaml"))


@pytest.fixture(scope="module")
def recordings():
    return {d.stem: (load_demo(d), perform(load_demo(d), OraclePerception())) for d in DEMOS}


def test_shipped_demos_yield_the_shipped_domain(recordings, tmp_path):
    learned = merge([a for _, rec in recordings.values() for a in learn(rec)])
    from domains.buttons.predicates import vocabulary

    library.save(learned, vocabulary(), tmp_path)
    assert (tmp_path / "domain.pddl").read_text() == (ROOT / "domains/buttons/domain.pddl").read_text()
    shipped = library.load(ROOT / "domains/buttons")
    assert [a.schema for a in learned] == [a.schema for a in shipped]
    for a, b in zip(learned, shipped, strict=True):
        for s, t in zip(a.steps, b.steps, strict=True):
            if hasattr(s, "relative"):
                assert np.allclose(s.relative, t.relative, atol=1e-4), (a.schema.name, s, t)


def test_recordings_are_versioned_and_reload(recordings):
    demo, rec = recordings["pick_insert_small"]
    data = yaml.safe_load(yaml.safe_dump(recording_dict(demo, rec)))
    assert data["version"] == 1
    again = recording_from_dict(data, "test")
    assert [r.before for r in again] == [r.before for r in rec]
    assert [a.schema for a in learn(again)] == [a.schema for a in learn(rec)]


def _bindings_for(action, scene, truth):
    """Ground an action in a fresh scene: the first objects of the right types that satisfy it."""
    from itertools import product

    from domains.buttons.predicates import vocabulary

    vocab = vocabulary(scene.object_names)
    options = [[o for o, t in vocab.objects.items() if vocab.is_a(t, kind)] for _, kind in action.schema.parameters]
    for args in product(*options):
        pre, _, _ = action.schema.ground(args)
        if pre <= truth:
            return args
    return None


@pytest.mark.parametrize("demo", [d.stem for d in DEMOS])
@pytest.mark.parametrize("seed", [201, 202])
def test_replayed_skills_reproduce_their_effects(demo, seed):
    actions = {a.schema.name: a for a in library.load(ROOT / "domains/buttons")}
    names = [a["name"] for a in yaml.safe_load((ROOT / "demos" / f"{demo}.yaml").read_text())["actions"]]
    scene = random_scene(seed, allow_side=False, slot_probability=0.5 if "take_out" in demo else 0.0)
    with Cell(scene) as cell:
        ex = CellExecutor(cell, OraclePerception(), SceneManager(scene.object_names))
        for name in names:
            truth = truth_state(cell)
            args = _bindings_for(actions[name], scene, truth)
            if args is None:
                pytest.skip(f"scene {seed} offers no binding for {name}")  # not on the allow-list: CI fails
            root = action_subtree(actions[name], args)
            setup_tree(root, ex, [])
            assert tick_to_end(root) == Status.SUCCESS, (name, args)
            _, add, delete = actions[name].schema.ground(args)
            truth = truth_state(cell)
            assert add <= truth and not (delete - add) & truth, (name, args, sorted(map(str, truth)))


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"version": 2}, "'version' must be 1"),
        ({"version": 1, "scene": {"seed": 1}, "actions": []}, "'actions' must be a non-empty list"),
        (
            {"version": 1, "scene": {"seed": 1}, "actions": [{"name": "x", "steps": ["squeeze"]}]},
            "step 1: expected 'open', 'close' or",
        ),
        (
            {
                "version": 1,
                "scene": {"seed": 1},
                "actions": [{"name": "x", "steps": [{"move": {"ref": "moon", "xyz": [0, 0, 0]}}]}],
            },
            "unknown reference 'moon'; valid: world",
        ),
        (
            {
                "version": 1,
                "scene": {"seed": 1},
                "actions": [{"name": "x", "steps": [{"move": {"ref": "red_button", "xyz": [0, 0]}}]}],
            },
            "'xyz' must be a list of 3 numbers",
        ),
        (
            {
                "version": 1,
                "scene": {"seed": 1},
                "actions": [{"name": "x", "steps": [{"move": {"ref": "red_button", "xyz": [0, 0, 0], "mode": "fly"}}]}],
            },
            "unknown mode 'fly'; valid: joint, linear",
        ),
        (
            {
                "version": 1,
                "scene": {"objects": {"blue_button": {"xy": [0, 0]}}},
                "actions": [{"name": "x", "steps": []}],
            },
            "unknown object; catalogue",
        ),
    ],
)
def test_malformed_demo_is_one_clear_line(data, message):
    with pytest.raises(DemoError, match=message) as info:
        parse_demo(data, "demo.yaml")
    assert "\n" not in str(info.value)


def test_unreachable_demo_pose_is_reported():
    data = {
        "version": 1,
        "scene": {"seed": 5},
        "actions": [{"name": "reach", "steps": [{"move": {"ref": "world", "xyz": [1.6, 0, 0.1]}}, "close"]}],
    }
    with pytest.raises(DemoError, match="reach step 1: .*unreachable"):
        perform(parse_demo(data, "demo.yaml"), OraclePerception())
