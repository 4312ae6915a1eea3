"""Walking-gait generation: footsteps, a LIPM preview-control CoM plan, whole-body IK, via points."""
