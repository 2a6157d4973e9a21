"""How the learner's executables turn what stopped them into an exit status."""

from __future__ import annotations

import pytest

from grasp_learner.exits import BAD_INPUT, INTERRUPTED, exit_status


def _raised_from(cause: BaseException) -> SystemError:
    """A ``SystemError`` as CPython raises it when C code returns with ``cause`` pending."""
    try:
        try:
            raise cause
        except BaseException as pending:
            raise SystemError("take_response returned a result with an exception set") from pending
    except SystemError as error:
        return error


def test_an_interrupt_is_130_also_when_it_landed_in_a_callback_from_c() -> None:
    assert exit_status("demonstrate", None, KeyboardInterrupt(), (ValueError,)) == INTERRUPTED
    wrapped = _raised_from(KeyboardInterrupt())
    assert exit_status("demonstrate", None, wrapped, (ValueError,)) == INTERRUPTED


def test_other_errors_keep_their_status_or_their_traceback(capsys) -> None:
    assert exit_status("train", None, ValueError("bad n_epochs"), (ValueError,)) == BAD_INPUT
    assert capsys.readouterr().err == "train: bad n_epochs\n"
    wrapped = _raised_from(RuntimeError("a bug"))
    with pytest.raises(SystemError):  # not an interrupt: a bug worth its traceback
        exit_status("train", None, wrapped, (ValueError,))
