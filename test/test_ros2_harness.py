"""The test harness's ``ros2`` runner on a stand-in that hangs: where it hung is shown, it
is run once more, and a second hang fails the test."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

HANGS_FIRST = """#!{python}
import sys, time
from pathlib import Path
marker = Path({marker!r})
if {always} or not marker.exists():
    marker.touch()
    print("value is: 0.0", flush=True)
    time.sleep(600)  # the stand-in's shutdown that never ends
print("value is: 0.0")
"""


@pytest.fixture
def stand_in(request, tmp_path: Path):
    """``stand_in(always)``: test/conftest.py's ``Ros2`` on a script that hangs (always, or
    the first time only)."""
    plugins = request.config.pluginmanager.get_plugins()
    ros2_class = next(p.Ros2 for p in plugins if hasattr(p, "Ros2"))

    def make(always: bool):
        exe = tmp_path / "ros2"
        marker = str(tmp_path / "ran")
        exe.write_text(HANGS_FIRST.format(python=sys.executable, marker=marker, always=always))
        exe.chmod(0o755)
        return ros2_class(str(exe))

    return make


def test_a_verb_that_hangs_once_is_run_again_and_the_hang_shown(stand_in) -> None:
    with pytest.warns(UserWarning, match="hung once") as caught:
        done = stand_in(False).run("param", "get", domain=0, timeout=2.0)
    assert done.returncode == 0 and done.stdout == "value is: 0.0\n"
    trace = str(caught[0].message)
    assert "value is: 0.0" in trace and "line 8" in trace  # faulthandler: where it waited


def test_a_verb_that_hangs_twice_fails_the_test(stand_in) -> None:
    with pytest.raises(pytest.fail.Exception, match=r"did not end within 2\.0 s, twice"):
        stand_in(True).run("param", "get", domain=0, timeout=2.0)
