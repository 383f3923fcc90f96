"""``python -m legged_design.optimize``: see :mod:`legged_design.stages.optimize`."""

from legged_design.stages.optimize import main

if __name__ == "__main__":
    main()
