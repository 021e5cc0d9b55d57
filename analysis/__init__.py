"""Results -> tables, figures, notebook. Reads only the run files (agents.schema), never
the training code."""
