"""The bus: the one seam to Eclipse Zenoh (:mod:`~ma2k_bus.bus.session`) and recording and
replaying what crosses it (:mod:`~ma2k_bus.bus.record`).

Only this package and the process packages (``searcher``, ``parent``, ``robotd``) import
zenoh.
"""

from ma2k_bus.bus.session import (DEFAULT_ENDPOINT, BusOptions, Drops, Inbox, Presence, free_tcp_endpoint,
                                  open_session, publisher, zenoh_config)

__all__ = ["DEFAULT_ENDPOINT", "BusOptions", "Drops", "Inbox", "Presence", "free_tcp_endpoint", "open_session",
           "publisher", "zenoh_config"]
