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


def test_every_executable_shares_the_rule_and_a_recorder_ends_well_on_ctrl_c(capsys) -> None:
    from grasp_bag.storage.common import BagError
    from grasp_runtime import process

    # A recorder, a player, a server: the stop signal is their normal end.
    assert process.exit_status("record", KeyboardInterrupt(), interrupted=0) == 0
    assert process.exit_status("sim_node", _raised_from(KeyboardInterrupt()), interrupted=0) == 0
    failed = process.exit_status("record", BagError("bag", "disk full"), failures=(BagError,))
    assert failed == process.FAILED == 1
    bad = process.exit_status("bag", BagError("x.mcap", "not a bag"), bad_input=(BagError,))
    assert bad == process.BAD_INPUT == 2
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("record: ") and "disk full" in err[0]
    assert err[1].startswith("bag: ") and "not a bag" in err[1]
    with pytest.raises(ZeroDivisionError):  # a bug keeps its traceback everywhere
        process.exit_status("record", ZeroDivisionError(), failures=(BagError,), interrupted=0)
