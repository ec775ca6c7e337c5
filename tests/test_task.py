"""Tests of what is read straight off a task (timescale.experiment.task): scheme parsing."""

from __future__ import annotations

import pytest

from timescale.control import SCHEMES
from timescale.exceptions import SettingsError
from timescale.experiment import (
    parse_schemes,
)


def test_parse_schemes() -> None:
    """'all' expands in order, comma lists are split and de-duplicated, unknown names raise."""
    assert parse_schemes("all") == tuple(SCHEMES)
    assert parse_schemes("time_scaling, tracking,time_scaling") == ("time_scaling", "tracking")
    assert parse_schemes(["tracking", "all"]) == ("tracking", "dahl_nielsen", "time_scaling")
    with pytest.raises(SettingsError, match="nonsense"):
        parse_schemes("tracking,nonsense")
