"""``python -m legged_design.cot``: see :mod:`legged_design.stages.cot`."""

from legged_design.stages.cot import main

if __name__ == "__main__":
    main()
