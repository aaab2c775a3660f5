import pytest

from rx200_learn.tasks import Task, TaskError
from rx200_learn.tasks.registry import TASKS, make_task, task_names

NAMES = ["teach_and_repeat", "click_to_grab", "pick_and_sort", "pick_and_stack", "line_them_up",
         "stack_them_high", "to_the_sky", "click_to_stack"]
SECONDS = {"teach_and_repeat": 120, "click_to_grab": 60, "pick_and_sort": 180, "pick_and_stack": 180,
           "line_them_up": 600, "stack_them_high": 600, "to_the_sky": 600, "click_to_stack": 60}


def test_registry_has_the_seven_course_tasks_and_click_to_stack():
    assert task_names() == NAMES
    for name, cls in TASKS.items():
        assert issubclass(cls, Task) and cls.name == name
        assert cls.env_name == "".join(w.capitalize() for w in name.split("_"))
        assert cls.max_episode_seconds == SECONDS[name]
        assert make_task(name, 3).level == 3


def test_unknown_task_lists_the_names():
    with pytest.raises(TaskError, match="unknown task 'sort'.*pick_and_sort.*to_the_sky"):
        make_task("sort", 1)


@pytest.mark.parametrize("level", [0, 5, "1", None])
def test_invalid_level(level):
    with pytest.raises(TaskError, match="level must be one of"):
        make_task("line_them_up", level)
