"""Grading: a submission folder and a rubric, run as a sweep, scored for Gradescope.

A submission's `manifest.yaml` names the files that play the labs' roles (`manifest.py`); a
rubric lists the cases and the points per figure, with an optional hidden file of more cases
(`rubric.py`); every case of every submission runs as one sweep (`grader.py`, on
`anno_drake.sweep`), and each run is scored from the lab's JSON into Gradescope's
`results.json`, a markdown report and a class table (`scoring.py`).
"""
