"""``python -m legged_design.pipeline``: see :mod:`legged_design.stages.pipeline`."""

from legged_design.stages.pipeline import main

if __name__ == "__main__":
    main()
