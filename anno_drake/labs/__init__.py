"""The five labs, one module each (`Make<Lab>Diagram` and `Run<Lab>`), and what the two
velocity labs share (`velocity`). They wire the arm, the systems and Lab 5's parts, and run
them through the harness."""
