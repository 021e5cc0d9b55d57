"""The builders of the committed documents of evidence, apart from the library they use (the
analysis package around them): each reads committed run files and writes its document, every
number in it computed from those files.

    reproduction   REPRODUCTION.md, the thesis's claims C1 to C5 against the reproduction study
                   (results/reproduction/), and its figures: `sweep reproduction`
    pruning        PRUNING.md, what pruning saves on a real search (results/pruning/), and its
                   figure: `sweep pruning` (`--replay` first replays the pruners)
    notebook       analysis/notebooks/explore_results.ipynb executed with its outputs: `sweep notebook`
    document       what the two documents share: Doc (the document being written, with its
                   figures), markdown_table and the number formatters

Each command takes `--check`: it writes nothing and exits 1 where the committed document differs
from what the code and the data give, and a test runs each with --check
(tests/test_reproduction.py, tests/test_tune_pruning.py, tests/test_analysis_notebook.py), so
no document can drift. The commands are launcher.commands.reproduction, .pruning and .notebook.
"""
