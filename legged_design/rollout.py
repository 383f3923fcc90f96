"""``python -m legged_design.rollout``: see :mod:`legged_design.stages.rollout`."""

from legged_design.stages.rollout import main

if __name__ == "__main__":
    main()
