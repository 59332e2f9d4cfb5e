"""What a run shows: Meshcat recordings, matplotlib plots, each lab's visuals, the arm trace
sampled between chunks, plain-text tables and the report across the labs. The layer above
the labs: it reads their figures and constants."""
