"""PackML table against an independent listing of ISA-TR88.00.02's state model."""
import pytest

from controller.sequencer.packml import (COMMAND_TABLE, STATE_COMPLETE, Command, IllegalCommand,
                               PackMLMachine, State, allowed_commands)

S, C = State, Command

# written out by hand from the standard's state diagram (not derived from the module)
EXPECTED = {
    (S.IDLE, C.START): S.STARTING,
    (S.STOPPED, C.RESET): S.RESETTING, (S.COMPLETE, C.RESET): S.RESETTING,
    (S.EXECUTE, C.HOLD): S.HOLDING, (S.SUSPENDED, C.HOLD): S.HOLDING,
    (S.SUSPENDING, C.HOLD): S.HOLDING, (S.UNSUSPENDING, C.HOLD): S.HOLDING,
    (S.HELD, C.UNHOLD): S.UNHOLDING,
    (S.EXECUTE, C.SUSPEND): S.SUSPENDING, (S.SUSPENDED, C.UNSUSPEND): S.UNSUSPENDING,
    (S.ABORTED, C.CLEAR): S.CLEARING,
}
for st in [S.RESETTING, S.IDLE, S.STARTING, S.EXECUTE, S.COMPLETING, S.COMPLETE, S.HOLDING,
           S.HELD, S.UNHOLDING, S.SUSPENDING, S.SUSPENDED, S.UNSUSPENDING]:
    EXPECTED[(st, C.STOP)] = S.STOPPING
for st in [S.STOPPED, S.RESETTING, S.IDLE, S.STARTING, S.EXECUTE, S.COMPLETING, S.COMPLETE,
           S.HOLDING, S.HELD, S.UNHOLDING, S.SUSPENDING, S.SUSPENDED, S.UNSUSPENDING,
           S.STOPPING, S.CLEARING]:
    EXPECTED[(st, C.ABORT)] = S.ABORTING


def test_command_table_is_the_standard():
    assert COMMAND_TABLE == EXPECTED


def test_state_complete_chain():
    assert STATE_COMPLETE == {
        S.RESETTING: S.IDLE, S.STARTING: S.EXECUTE, S.EXECUTE: S.COMPLETING,
        S.COMPLETING: S.COMPLETE, S.HOLDING: S.HELD, S.UNHOLDING: S.EXECUTE,
        S.SUSPENDING: S.SUSPENDED, S.UNSUSPENDING: S.EXECUTE, S.STOPPING: S.STOPPED,
        S.ABORTING: S.ABORTED, S.CLEARING: S.STOPPED}
    assert len(State) == 17 and len(Command) == 9


@pytest.mark.parametrize("state,command", [(s, c) for s in State for c in Command
                                           if (s, c) not in EXPECTED])
def test_illegal_commands_refused_naming_state(state, command):
    m = PackMLMachine(state)
    with pytest.raises(IllegalCommand) as ei:
        m.command(command)
    assert str(state) in str(ei.value) and str(command) in str(ei.value)
    assert m.state is state and m.history == []


def test_full_cycle_and_history():
    m = PackMLMachine()
    seen = []
    m.subscribe(seen.append)
    m.command(C.RESET); m.complete()
    m.command(C.START); m.complete()
    assert m.state is S.EXECUTE
    m.command(C.HOLD, "lens fault"); m.complete()
    assert m.state is S.HELD and m.reason == "lens fault"
    with pytest.raises(IllegalCommand, match="accepted there: Stop, Unhold, Abort"):
        m.command(C.START)
    m.command(C.ABORT, "estop"); m.complete()
    m.command(C.CLEAR); m.complete()
    assert m.state is S.STOPPED
    assert [t.target for t in seen][-2:] == [S.CLEARING, S.STOPPED]
    with pytest.raises(RuntimeError, match="wait state"):
        m.complete()
    assert allowed_commands(S.ABORTED) == [C.CLEAR]
