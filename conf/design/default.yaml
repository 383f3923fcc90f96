# PEA design (stage optimize): bounds, cost J and the BO loop; schema legged_design/config/design.py.
added_mass: null
grid_resolution: 20
