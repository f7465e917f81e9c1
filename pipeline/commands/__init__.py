"""One module per CLI command: argument parsing and file I/O of that command.

Numerics live in the library modules; a command reads its inputs, calls them
and writes its outputs atomically (:mod:`pipeline.ioutil`).
"""
