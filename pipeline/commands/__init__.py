"""One module per CLI command: its arguments, their checks and its printing.

A command that makes a file the validate pipeline also makes (``simulate``,
``track``, ``entry-state``, ``accel``) calls that stage's compute function
(:mod:`pipeline.stages`) and writes what it returns, atomically
(:mod:`pipeline.ioutil`); only the commands speak of command-line options.
"""
