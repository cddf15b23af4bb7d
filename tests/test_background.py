"""Tests of ffspace._background: helper processes with an inline fallback."""

from __future__ import annotations

import os
import sys

import pytest

from ffspace._background import Background


def _pid_and_square(x):
    return os.getpid(), x * x


def _fail(message):
    raise ValueError(message)


def _imported(name):
    return name in sys.modules


@pytest.mark.parametrize("workers", [0, 2])
def test_results_and_errors_come_back_through_futures(workers):
    with Background(workers=workers) as bg:
        pid, value = bg.submit(_pid_and_square, 7).result()
        assert value == 49
        assert (pid != os.getpid()) == bg.parallel
        with pytest.raises(ValueError, match="broken figure"):
            bg.submit(_fail, "broken figure").result()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="helpers are forked on Linux only")
def test_helpers_run_in_parallel_and_preload_modules():
    with Background(workers=2, preload=("xml.dom.minidom",)) as bg:
        assert bg.parallel
        pids = {bg.submit(_pid_and_square, k).result()[0] for k in range(6)}
        assert os.getpid() not in pids
        assert bg.submit(_imported, "xml.dom.minidom").result()
