"""The parent process (``ma2k plan --distributed``): finds two idle searchers, hands them
the plan, checks and joins their half paths (:mod:`~ma2k_bus.parent.run`)."""
