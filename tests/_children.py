"""Child processes of the signal tests (shared test helper).

Used by tests/test_trust_second.py and tests/test_horizon.py: a child that must act on
SIGINT starts with SIGINT, SIGTERM and SIGHUP at their default actions, whatever the
test process was left with (an ignored signal survives exec: a suite started in the
background ignores SIGINT, and then so would the child).
"""

import signal


def default_signals():
    """In a child before exec: SIGINT, SIGTERM and SIGHUP at their default actions."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_DFL)
