from __future__ import annotations

import pytest

from crowdsim.errors import UserError
from crowdsim.sweep.tasks import expand_tasks, override_grid, parse_seeds, scenario_labels

from .fakes import fake_loader


def test_parse_seeds_forms() -> None:
    assert parse_seeds("0:4") == [0, 1, 2, 3]
    assert parse_seeds("10:20:5") == [10, 15]
    assert parse_seeds("7") == [7]
    assert parse_seeds("0:2, 5, 1") == [0, 1, 5]


@pytest.mark.parametrize("bad", ["", "a", "5:2", "0:0", "0:5:0", "-1", "1:", "0:3,", "1.5"])
def test_parse_seeds_rejects(bad: str) -> None:
    with pytest.raises(UserError, match="--seeds"):
        parse_seeds(bad)


def test_override_grid_axes() -> None:
    grid = override_grid(["a=1", "b=x", "a=2", "b=y", "a=1"])
    assert grid == [("a=1", "b=x"), ("a=1", "b=y"), ("a=2", "b=x"), ("a=2", "b=y")]
    assert override_grid([]) == [()]
    assert override_grid(["v=[1, 2]"]) == [("v=[1, 2]",)]  # values may hold commas
    with pytest.raises(UserError, match="key.path=value"):
        override_grid(["duration"])
    with pytest.raises(UserError, match="empty key"):
        override_grid(["=3"])


def test_labels_disambiguate_same_stem(tmp_path) -> None:
    (tmp_path / "x").mkdir()
    assert scenario_labels(["a.yaml", "b.yaml"]) == ["a", "b"]
    assert scenario_labels(["a.yaml", "x/a.yaml"]) == ["a.yaml", "x/a.yaml"]


def test_expand_cross_product_and_stable_ids() -> None:
    tasks = expand_tasks(["s1.yaml", "s2.yaml"], [0, 1, 2], ["k=1", "k=2"], loader=fake_loader)
    assert len(tasks) == 2 * 2 * 3
    assert [(t.scenario, t.overrides, t.seed) for t in tasks[:4]] == [
        ("s1", ("k=1",), 0),
        ("s1", ("k=1",), 1),
        ("s1", ("k=1",), 2),
        ("s1", ("k=2",), 0),
    ]
    assert len({t.task_id for t in tasks}) == len(tasks)
    again = expand_tasks(["s1.yaml", "s2.yaml"], [2, 1, 0], ["k=1", "k=2"], loader=fake_loader)
    assert {t.task_id for t in again} == {t.task_id for t in tasks}  # order-free ids
    other_backend = expand_tasks(["s1.yaml"], [0], ["k=1"], backend="lip", loader=fake_loader)
    assert other_backend[0].task_id != tasks[0].task_id
    # the same file twice is one set of tasks
    assert len(expand_tasks(["s1.yaml", "./s1.yaml"], [0], loader=fake_loader)) == 1


def test_expand_rejects_bad_input() -> None:
    with pytest.raises(UserError, match="no scenario"):
        expand_tasks([], [0], loader=fake_loader)
    with pytest.raises(UserError, match="backend"):
        expand_tasks(["a.yaml"], [0], backend="bullet", loader=fake_loader)


def test_expand_validates_real_scenarios(tmp_path) -> None:
    from crowdsim.scenario import builtin_scenario_path

    demo = builtin_scenario_path("demo")
    straight = "robots.0.planner={name: straight}"  # needs no planner weights
    tasks = expand_tasks([demo], [0, 1], ["duration=2", "robots.0.backend=lip", straight])
    assert tasks[0].spec.duration == 2.0 and tasks[0].spec.robots[0].backend == "lip"
    # ids follow the resolved scenario: an equivalent spelling is the same task
    same = expand_tasks([demo], [0, 1], ["duration=2.0", "robots.0.backend=lip", straight])
    assert [t.task_id for t in same] == [t.task_id for t in tasks]
    with pytest.raises(UserError, match="durration"):
        expand_tasks([demo], [0], ["durration=2", straight])
    with pytest.raises(UserError, match="duration"):
        expand_tasks([demo], [0], ["duration=-1", straight])
    with pytest.raises(UserError, match="not found"):
        expand_tasks([tmp_path / "missing.yaml"], [0])
