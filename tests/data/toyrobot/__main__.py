"""``python -m toyrobot`` rewrites its model.xml (``model.main``)."""

from toyrobot.model import main

main()
