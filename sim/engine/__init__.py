"""How a run is stepped, besides the per-step loop of ``sim.runner``: open-loop runs by
``mujoco.rollout`` in chunks (:mod:`sim.engine.rollout`), their balance measures from the
recorded arrays (:mod:`sim.engine.measures`), and batches of runs (:mod:`sim.engine.batch`)."""
