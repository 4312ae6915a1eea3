"""``python -m sim.robots.qrio`` rewrites its model.xml (``builder.main``)."""

from sim.robots.qrio.builder import main

main()
