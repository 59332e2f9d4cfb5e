"""Running a lab: the replaceable roles and their contracts, the watch on a role's output,
and advancing a simulation in chunks with a status line. Nothing here imports a lab; the
labs import it."""
