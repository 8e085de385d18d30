"""Reading pshell log files in tests (no pshell code involved)."""

import re

import numpy as np


def thermo_rows(logfile):
    """(header words, float array of rows) of the thermo table(s) of a log file: rows following a
    line starting with ``Step``, up to the first line that is not a row of numbers."""
    rows, header, inside = [], None, False
    with open(logfile) as fh:
        for line in fh:
            words = line.split()
            if words and words[0] == "Step":
                header, inside = words, True
            elif inside and len(words) == len(header) and re.fullmatch(r"-?\d+", words[0]):
                rows.append([float(w) for w in words])
            else:
                inside = False
    return header, np.array(rows)
