"""Every registered scene's parameter help is a short statement of what the parameter is
(at most 100 characters); the longer explanations are in docs/parameters.md."""

import pytest

from models import SCENES

MAX_HELP = 100


@pytest.mark.parametrize("name", list(SCENES))
def test_parameter_help_at_most_100_characters(name):
    schema = SCENES[name].schema()
    long = {p["name"]: len(p["doc"]) for p in schema["parameters"] if len(p["doc"]) > MAX_HELP}
    assert not long, f"{name}: help over {MAX_HELP} characters: {long}"

