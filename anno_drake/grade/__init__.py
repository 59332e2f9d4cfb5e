"""Grading: a submission folder and a rubric, run as a sweep, scored for Gradescope."""
