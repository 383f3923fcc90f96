# ODRI Bolt (resources/robots/bolt/): 6 joints, 1.342 kg, 2.7 N·m motors.
name: bolt
