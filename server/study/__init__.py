"""Study mode: the participants, their counterbalanced plan, trials, NASA-TLX, imported
physiological features and annotations in one SQLite database, and the paper's analysis."""
