# Labs 1 to 4 with the plant stepping every 0.5 ms instead of 1 ms (any of them takes this
# file with --scenario): the figures stay those of 1 ms, the run costs twice as much.
plant_config:
  time_step: 0.0005
