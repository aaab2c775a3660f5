"""The built-in tasks: name -> ``module:Class`` (imports nothing). The one list of them: the task registry loads
the classes from it, and the gym ids ``rx200_learn/<Class>-v0`` are derived from it (``envs.registration``)."""

BUILTIN_TASKS: dict[str, str] = {
    "teach_and_repeat": "rx200_learn.tasks.teach_and_repeat:TeachAndRepeat",
    "click_to_grab": "rx200_learn.tasks.click_to_grab:ClickToGrab",
    "pick_and_sort": "rx200_learn.tasks.pick_and_sort:PickAndSort",
    "pick_and_stack": "rx200_learn.tasks.pick_and_stack:PickAndStack",
    "line_them_up": "rx200_learn.tasks.line_them_up:LineThemUp",
    "stack_them_high": "rx200_learn.tasks.stack_them_high:StackThemHigh",
    "to_the_sky": "rx200_learn.tasks.to_the_sky:ToTheSky",
    "click_to_stack": "rx200_learn.tasks.click_to_stack:ClickToStack",  # click_to_grab onto a stack (skill data)
}


def env_name(path: str) -> str:
    """The CamelCase env name of a built-in task: its class name (each class's ``env_name``)."""
    return path.rpartition(":")[2]
