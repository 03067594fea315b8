"""Layer 5: the operator's web page, served by the process that runs the sequence."""

from breaker.web.app import create_app
from breaker.web.server import OperatorServer
from breaker.web.session import Event, Session

__all__ = [
    "Event",
    "OperatorServer",
    "Session",
    "create_app",
]
