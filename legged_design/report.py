"""``python -m legged_design.report``: see :mod:`legged_design.stages.report`."""

from legged_design.stages.report import main

if __name__ == "__main__":
    main()
