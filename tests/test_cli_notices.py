"""The CLI announces numba compilations on an interactive stderr, and adds nothing to captured output."""

from __future__ import annotations

import io

from numba import njit

from manipctl.cli.notices import compile_notice


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def _fresh_kernel(module: str = "manipctl.tests_kernel"):
    def add_one(x):  # a new dispatcher: compiled at its first call
        return x + 1.0

    add_one.__module__ = module  # announced for manipctl's kernels, not for other code's
    return njit(cache=False)(add_one)


def test_a_compilation_is_announced_on_a_terminal():
    out = _Tty()
    kernel = _fresh_kernel()
    with compile_notice(out):
        assert kernel(1.0) == 2.0
        assert kernel(2.0) == 3.0  # compiled once: one start line and one end line
    lines = out.getvalue().splitlines()
    assert len(lines) == 2, lines
    assert lines[0].startswith("compiling ") and "add_one" in lines[0] and "cached for later runs" in lines[0]
    assert lines[1].startswith("compiled ") and "add_one" in lines[1] and lines[1].endswith(" s")


def test_nothing_is_added_when_stderr_is_not_a_terminal():
    out = io.StringIO()
    kernel = _fresh_kernel()
    with compile_notice(out):
        assert kernel(1.0) == 2.0
    assert out.getvalue() == ""


def test_other_code_is_not_announced():
    out = _Tty()
    kernel = _fresh_kernel("numba.np.somewhere")
    with compile_notice(out):
        assert kernel(1.0) == 2.0
    assert out.getvalue() == ""


def test_no_listener_stays_installed():
    out = _Tty()
    with compile_notice(out):
        pass
    kernel = _fresh_kernel()
    assert kernel(1.0) == 2.0
    assert out.getvalue() == ""
