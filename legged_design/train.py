"""``python -m legged_design.train``: see :mod:`legged_design.stages.train`."""

from legged_design.stages.train import main

if __name__ == "__main__":
    main()
