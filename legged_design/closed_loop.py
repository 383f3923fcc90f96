"""``python -m legged_design.closed_loop``: see :mod:`legged_design.stages.closed_loop`."""

from legged_design.stages.closed_loop import main

if __name__ == "__main__":
    main()
