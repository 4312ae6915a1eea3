"""``python -m sim.robots.hoap2`` rewrites its model.xml (``builder.main``)."""

from sim.robots.hoap2.builder import main

main()
