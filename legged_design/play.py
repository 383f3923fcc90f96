"""``python -m legged_design.play``: see :mod:`legged_design.stages.play`."""

from legged_design.stages.play import main

if __name__ == "__main__":
    main()
