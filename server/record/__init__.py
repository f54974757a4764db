"""Recordings: every trial and, on request, any session, as MCAP files that open in Foxglove.

``Recorder`` is the runtime's hook (cheap calls from the hot paths, a writer thread of its
own); ``iter_messages`` reads a recording back, finished or cut short by a kill, and
``export_csv`` writes its series channels as CSV.
"""

from .export import export_csv, iter_messages
from .recorder import Recorder, RecordError
from .schemas import CHANNELS, SERIES

__all__ = ["CHANNELS", "SERIES", "Recorder", "RecordError", "export_csv", "iter_messages"]
