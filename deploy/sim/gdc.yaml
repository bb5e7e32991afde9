# The GDC building (data/gdc) for `liftnav up`: the robot starts in front of the east elevator
# on floor 2. Every other field is the default of services/hw_bridge/sim_config.py.
seed: 7
robot:
  start: "2:elevator_east_front"
people:
  per_floor: 4
