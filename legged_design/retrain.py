"""``python -m legged_design.retrain``: see :mod:`legged_design.stages.retrain`."""

from legged_design.stages.retrain import main

if __name__ == "__main__":
    main()
