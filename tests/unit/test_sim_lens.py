"""sim.sim_lens.EF232Controller: bad lines are answered, never raised (issue 14)."""
from __future__ import annotations

import pytest

from sim.sim_lens import EF232Controller, SimLens


@pytest.mark.parametrize("verbose", [True, False])
@pytest.mark.parametrize("line", ["\ufffd", "fa1\ufffd0", "s\x00n", "\u00e4"])
def test_a_non_ascii_or_control_character_is_err1(line, verbose):
    ctl = EF232Controller()
    ctl.verbose = verbose
    echo = "".join(c if " " <= c <= "~" else "?" for c in line)
    out = b"".join(c.data for c in ctl.handle(line))
    assert out == ((echo + "\r") if verbose else "").encode() + b"ERR1\r"
    assert out.decode("ascii")                     # replies are ASCII
    assert b"".join(c.data for c in ctl.handle("sn")) == (b"sn\rOK\r" if verbose else b"") + b"10342\r"


def test_the_sim_lens_keeps_working_after_noise_on_its_transport():
    lens = SimLens(timeout_s=0.05)
    lens.connect()
    lens._t.write("\u00e9\r".encode("latin-1"))     # noise on the line, as a real port may see
    lens._t.reset_input_buffer()
    lens.initialize()
    assert lens.set_focus(300) == 300
    lens.close()
