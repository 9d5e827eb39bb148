"""Measurements and studies: the benchmarks (:mod:`~ma2k_bus.studies.bench`, with the bus
probe :mod:`~ma2k_bus.studies.busprobe`), the original thesis's parameter studies
(:mod:`~ma2k_bus.studies.sweep`) and the results page that gathers them
(:mod:`~ma2k_bus.studies.results`)."""
