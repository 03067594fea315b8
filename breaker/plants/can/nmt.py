"""CiA 301 network management: the node states, the NMT commands, and one node's state machine.

The controller is the NMT master: at start it resets the nodes' communication (which clears a
safe state latched by a previous controller) and starts them; a node that boots while the
controller runs (a restarted node) announces itself with its boot-up heartbeat (state 0) and is
started again by the controller. Only an operational node sends process data and obeys commands.
"""

from __future__ import annotations

from canopen.nmt import NmtBase

#: NMT states as the heartbeat reports them (CiA 301).
BOOT_UP = 0
STOPPED = 4
OPERATIONAL = 5
PRE_OPERATIONAL = 127

STATE_NAMES = {BOOT_UP: "boot-up", STOPPED: "stopped", OPERATIONAL: "operational", PRE_OPERATIONAL: "pre-operational"}

#: NMT command specifiers (first byte of the NMT frame, identifier 0x000).
START = 0x01
STOP = 0x02
ENTER_PRE_OPERATIONAL = 0x80
RESET_NODE = 0x81
RESET_COMMUNICATION = 0x82

COMMAND_NAMES = {
    START: "start",
    STOP: "stop",
    ENTER_PRE_OPERATIONAL: "enter pre-operational",
    RESET_NODE: "reset node",
    RESET_COMMUNICATION: "reset communication",
}


def state_name(state: int) -> str:
    """The CiA 301 name of a heartbeat state (``"state 17"`` for an unknown one)."""
    return STATE_NAMES.get(int(state), f"state {int(state)}")


class NmtStateMachine:
    """The NMT state of one device (here: every node the simulator plays, together), on
    python-canopen's NMT state machine (its command-to-state table, CiA 301).

    A reset (node or communication) goes through canopen's initialising state to the boot-up:
    the device is pre-operational again and the caller boots it (boot-up heartbeat). Unknown
    specifiers are ignored, as CiA 301 asks (canopen's table also holds the CiA 320 sleep and
    standby commands, which these devices do not implement).

    Args:
        state: The state to start in (after the boot-up: pre-operational).

    Attributes:
        resets: How many reset commands were obeyed.
    """

    def __init__(self, state: int = PRE_OPERATIONAL):
        self._nmt = NmtBase(0)
        self._nmt._state = int(state)  # canopen keeps the state here; set at power-on only
        self.resets = 0

    @property
    def state(self) -> int:
        """The current NMT state (as the heartbeat reports it)."""
        return int(self._nmt._state)

    def command(self, specifier: int) -> bool:
        """Obey one NMT command; whether it reset the node (the caller then boots again)."""
        if specifier not in COMMAND_NAMES:
            return False
        self._nmt.send_command(specifier)
        if self._nmt._state == BOOT_UP:  # initialising: the boot-up ends pre-operational
            self._nmt._state = PRE_OPERATIONAL
            self.resets += 1
            return True
        return False

    @property
    def operational(self) -> bool:
        """Whether process data may flow."""
        return self.state == OPERATIONAL
