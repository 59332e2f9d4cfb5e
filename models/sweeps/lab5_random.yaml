# Lab 5 on 40 random scenes (anno_drake.bell.random_scenes: bell, B and obstacle drawn where
# the scene passes the scenario loader's checks), each a full 100 s run, each against its own
# strike bound. On two cores: about 40 x 40 s / 2.
lab: lab5
random_scenes: {count: 40, seed: 1}
time_limit_s: 900
