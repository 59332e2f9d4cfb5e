# A 20 s Lab 5 run, for trying a bell ringer of your own quickly: the approach A -> B and two
# strikes (the default scene's first strike comes after about 8 s, then one every 7.5 s).
duration: 20.0
