"""The searcher process (``ma2k searcher``): one side of the distributed bidirectional
search, serving plan after plan on the bus (:mod:`~ma2k_bus.searcher.service`)."""
