"""``python -m legged_design.velocity``: see :mod:`legged_design.stages.velocity`."""

from legged_design.stages.velocity import main

if __name__ == "__main__":
    main()
