# Lab 5's default scene under three realism profiles and two seeds (6 cases), 20 s each (the
# approach and two strikes): how the jitter and noise move the strikes and the clearance.
lab: lab5
realism: [ideal, course, noisy]
seeds: [0, 1]
scenario_text: ["{duration: 20}"]
